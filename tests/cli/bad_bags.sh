#!/bin/bash
# `semfuse run --bag` on broken copies of a good bag and its topic mapping: each failure must
# be a clear error naming the file and the topic or record, with exit status 1, and must
# not touch the good bag. Prints one line per case.
set -uo pipefail
semfuse=$1 bag=$2 topics=$3 work=$4
rm -rf "$work" && mkdir -p "$work"
before=$(md5sum < "$bag")
run() {  # NAME BAG TOPICS
  local out
  out=$("$semfuse" run --bag "$2" --topics "$3" --out "$work/out-$1" --playback fast 2>&1 | grep -v '^pipeline:' | tail -1)
  echo "$1: exit ${PIPESTATUS[0]}: $out"
}
size=$(stat -c %s "$bag")
head -c $((size / 2)) "$bag" > "$work/truncated.mcap"
run truncated "$work/truncated.mcap" "$topics"
# A byte of the first scan's chunk flipped (past the first 64 KiB: the chunk's stored data).
cp "$bag" "$work/crc.mcap"
printf '\xff\xfe\xfd\xfc' | dd of="$work/crc.mcap" bs=1 seek=200000 conv=notrunc status=none
run bad_crc "$work/crc.mcap" "$topics"
sed 's#/points#/nope#' "$topics" > "$work/missing_topic.yaml"
run missing_topic "$bag" "$work/missing_topic.yaml"
sed 's#topic: /\(.*\)/points#topic: /rgb_top/camera_info#' "$topics" > "$work/wrong_schema.yaml"
run wrong_schema "$bag" "$work/wrong_schema.yaml"
[ "$(md5sum < "$bag")" = "$before" ] && echo "good bag untouched"
