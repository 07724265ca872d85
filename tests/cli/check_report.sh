#!/bin/bash
# Every picture and link of an HTML report exists, relative to the report's folder.
set -euo pipefail
html=$1
dir=$(dirname "$html")
n=0
while read -r ref; do
  [ -n "$ref" ] || continue
  if [ ! -f "$dir/$ref" ]; then
    echo "$html references $ref, which does not exist"
    exit 1
  fi
  n=$((n + 1))
done < <(grep -o -E '(src|href)="[^"]+"' "$html" | sed -E 's/^(src|href)="//; s/"$//' | sort -u)
if [ "$n" -lt 5 ]; then
  echo "$html references only $n files"
  exit 1
fi
echo "all $n files that $html references exist"
