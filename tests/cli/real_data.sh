#!/bin/bash
# The real networks on the real data of ../shared: the KITTI frame fused into its scan with
# at least 80 % of the car boxes' points labelled car, and persons in the thermal lab image.
# Exit 77 (skipped) where ../shared is absent. Run from the repository (the model configs'
# paths are relative to it).
set -euo pipefail
semfuse=$1 out=$2
shared=../shared
if [ ! -d "$shared/data/kitti_object_000008" ] || [ ! -d "$shared/models/enet_cityscapes" ]; then
  echo "../shared absent: skipped"
  exit 77
fi
rm -rf "$out"
"$semfuse" kitti-frame --kitti "$shared/data/kitti_object_000008" --out "$out/kitti" > "$out.kitti.log" 2>&1 || { cat "$out.kitti.log"; exit 1; }
for f in 000008_overlay.png 000008_fused_label.png 000008_cloud_fused.ply metrics.json report.md; do
  [ -f "$out/kitti/$f" ] || { echo "missing $out/kitti/$f"; exit 1; }
done
share=$(sed -n 's/.*car boxes labelled car: \*\*\([0-9.]*\) %.*/\1/p' "$out/kitti/report.md")
echo "points in the car boxes labelled car: $share %"
awk -v s="$share" 'BEGIN { exit !(s >= 80) }' || { echo "below the 80 % target"; exit 1; }
"$semfuse" thermal-detect --images "$shared/data/thermal_flir_jpeg/people_lab.jpg" --out "$out/thermal" > "$out.thermal.log" 2>&1 || { cat "$out.thermal.log"; exit 1; }
grep -E "people_lab.jpg: 240x240, [1-9][0-9]* person detections" "$out.thermal.log"
[ -f "$out/thermal/people_lab_detections.png" ]
echo "real data: kitti-frame and thermal-detect ok"
