#!/bin/bash
# `semfuse experiment labelprop --quick`: every step on tiny data writes every table; a
# second run resumes from the cache (no training) and gives the same results.
set -euo pipefail
semfuse=$1 model=$2 out=$3 config=$4
rm -rf "$out"
"$semfuse" --log-level warn experiment labelprop --quick --config "$config" --source-model "$model" --out "$out" > "$out.log" 2>&1 || { tail -30 "$out.log"; exit 1; }
for f in results.md results.csv metrics.json arms/camera-map-nointensity/last.pt arms/camera-map-nointensity-1024/last.pt arms/camera-map.seed2/last.pt pseudo/single-scan/sequences/01/poses.txt pseudo/camera-map-c0.5/sequences/00/poses.txt \
         virtual/sequences/00/poses.txt held-out/campus-1/gt/voxels.npz eval/camera-map/campus-1/metrics.json eval/single-scan.seed2/campus-1/metrics.json; do
  [ -f "$out/$f" ] || { echo "missing $out/$f"; exit 1; }
done
rows=$(sed -n '/^## Table 5/,/^The image projection/p' "$out/results.md" | grep -c '^| source')
[ "$rows" -eq 17 ] || { echo "Table 5 has $rows rows, not 17"; exit 1; }
# One row per arm and training seed: the 4 repeated arms twice (the quick mode's repeats).
[ "$(wc -l < "$out/results.csv")" -eq 22 ] || { echo "results.csv is not a header and 21 rows"; exit 1; }
# Every row has the header's fields (a name with a comma is quoted).
/usr/bin/python3 -c 'import csv, sys; rows = list(csv.reader(open(sys.argv[1]))); bad = [r[0] for r in rows if len(r) != len(rows[0])]; sys.exit("results.csv rows with another field count: %s" % bad if bad else 0)' "$out/results.csv"
# Self-training: the camera-map network (seed 1) starts both continued arms, and its own fused
# map labels the flights of one of them.
for arm in camera-map-self camera-map-more; do
  grep -q "experiment arm $arm\b" "$out/arms/$arm/report.md" || { echo "no training report of $arm"; exit 1; }
done
[ "$(grep -c "starting from $out/arms/camera-map/last.pt" "$out.log")" -eq 2 ] || { echo "the continued arms did not start from the camera-map network"; exit 1; }
[ -f "$out/pseudo/fused-map-of-camera-map/sequences/01/poses.txt" ] || { echo "no self-training pseudo-labels"; exit 1; }
grep -q '^| fused-map-of-camera-map | campus-6 |' "$out/results.md" || { echo "results.md: no self-training pseudo-label row"; exit 1; }
grep -q '^| source + virtual (from camera-map) | fused-map-of-camera-map | yes | 512 |' "$out/results.md" || { echo "results.md: no self-training arm"; exit 1; }
# The AdaBN arm: the source network adapted, not trained, its statistics kept with it.
[ -f "$out/arms/source-adabn/adapted.pt" ] || { echo "no AdaBN network"; exit 1; }
grep -q '^| source (pretrained), AdaBN | - | yes | 512 |.*| - |$' "$out/results.md" || { echo "results.md: no untrained AdaBN row"; exit 1; }
# The confidence sweep: its own pseudo-labels, less labelled at the higher threshold.
grep -q '^| camera-map-c0.5 | campus-6 |' "$out/results.md" || { echo "results.md: no pseudo-labels at confidence 0.5"; exit 1; }
grep -q '^| source + virtual | camera-map-c0.95 | yes | 512 |' "$out/results.md" || { echo "results.md: no 0.95 arm"; exit 1; }
labelled() { grep "^| $1 | campus-6 |" "$out/results.md" | awk -F'|' '{gsub(/[ %]/, "", $4); print $4}'; }
awk -v lo="$(labelled camera-map-c0.5)" -v hi="$(labelled camera-map-c0.95)" 'BEGIN { exit !(lo > hi) }' \
  || { echo "confidence 0.5 labels $(labelled camera-map-c0.5) %, 0.95 $(labelled camera-map-c0.95) %: not fewer at the higher"; exit 1; }
grep -q '^| source + virtual | camera-map | yes | 512 |.*\*\*[0-9.]* ± [0-9.]*\*\* |.*| 2 |' "$out/results.md" \
  || { echo "results.md: the camera-map row has no mean ± sd over 2 runs"; exit 1; }
# Table 4's 1024-column row: that network's input is the OS0-128's full width.
grep -q '^| source + virtual | camera-map | - | 1024 |' "$out/results.md" || { echo "results.md: no 1024-column row"; exit 1; }
grep -q '^| class .*single, 1024, without intensity' "$out/results.md" || { echo "results.md: Table 4 has no 1024-column column"; exit 1; }
for t in "Table 4" "Table 6" "Pseudo-labels" "The paper's findings"; do
  grep -q "## $t" "$out/results.md" || { echo "results.md lacks $t"; exit 1; }
done
cp "$out/results.csv" "$out.first.csv"
"$semfuse" --log-level warn experiment labelprop --quick --config "$config" --source-model "$model" --out "$out" > "$out.log2" 2>&1 || { tail -30 "$out.log2"; exit 1; }
if grep -q "training SalsaNext" "$out.log2"; then echo "the second run trained again"; exit 1; fi
cmp "$out/results.csv" "$out.first.csv" || { echo "the resumed run gave other results"; exit 1; }
# The kNN vote: the same trained networks evaluated again, into their own folder and tables;
# the plain run's tables stay as they were.
"$semfuse" --log-level warn experiment labelprop --quick --knn --arms camera-map --config "$config" --source-model "$model" --out "$out" > "$out.log3" 2>&1 || { tail -30 "$out.log3"; exit 1; }
if grep -q "training SalsaNext" "$out.log3"; then echo "the kNN run trained again"; exit 1; fi
grep -q '^  knn: true' "$out/eval-knn/camera-map.seed2/campus-1/config.yaml" || { echo "the kNN run's pipeline had no kNN vote"; exit 1; }
grep -q '^  knn: false' "$out/eval/camera-map.seed2/campus-1/config.yaml" || { echo "the plain run's pipeline config was overwritten"; exit 1; }
grep -q "kNN vote" "$out/results-knn.md" || { echo "results-knn.md does not say it used the kNN vote"; exit 1; }
[ "$(wc -l < "$out/results-knn.csv")" -eq 4 ] || { echo "results-knn.csv is not a header and 3 rows (source, camera-map twice)"; exit 1; }
cmp "$out/results.csv" "$out.first.csv" || { echo "the kNN run overwrote results.csv"; exit 1; }
# The cache is reused only under the settings it was made with: another schedule for a trained
# arm is an error naming the arm's recipe and what differs, and nothing is trained or written.
if "$semfuse" --log-level warn experiment labelprop --quick --epochs 2 --arms camera-map --config "$config" --source-model "$model" --out "$out" > "$out.log4" 2>&1; then
  echo "a rerun with another --epochs reused the trained arms"; exit 1
fi
grep -q "arms/camera-map/recipe.json: the network of arm camera-map was made with other settings (epochs: 1 then, 2 now)" "$out.log4" \
  || { echo "the stale cache was not named:"; tail -5 "$out.log4"; exit 1; }
if grep -q "training SalsaNext" "$out.log4"; then echo "the refused run trained"; exit 1; fi
cmp "$out/results.csv" "$out.first.csv" || { echo "the refused run overwrote results.csv"; exit 1; }
echo "experiment quick: 17 arms, 4 of them over 2 training seeds, tables written, resumed run identical, kNN run beside it, a stale cache refused"
