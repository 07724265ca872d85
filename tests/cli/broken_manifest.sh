#!/bin/bash
# `semfuse run` on a copy of a sequence whose manifest lacks the LiDAR's width: the error
# must name the file and the field.
set -uo pipefail
semfuse=$1 sequence=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
cp -r "$sequence" "$work/seq"
sed -i '0,/^    width:/{/^    width:/d}' "$work/seq/sequence.yaml"
"$semfuse" run --sequence "$work/seq" --out "$work/out" --playback fast 2>&1
echo "exit status $?"
