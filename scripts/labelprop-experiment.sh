#!/usr/bin/env bash
# Label propagation end to end in the simulator (paper Sec. 3.5, Tables 3-4): pseudo-labels
# from the camera-only maps of two UAV flights, virtual OS0-128 scans of a tilted car drive,
# retraining of the source LiDAR network on the mix, and the LiDAR-only mIoU before and
# after on two flights that label propagation never saw (campus-1, disaster-1).
# Needs scripts/make-lidar-data.sh DATA first. Usage: scripts/labelprop-experiment.sh [DATA] [OUT]
#   defaults: data/lidar, data/labelprop. EPOCHS overrides the training's epochs.
set -euo pipefail
data=${1:-data/lidar}
out=${2:-data/labelprop}
semfuse=${SEMFUSE:-build/apps/semfuse}
source_model=${SOURCE_MODEL:-models/lidar/source_hdl64/best.pt}
mkdir -p "$out"
q() { "$semfuse" --log-level warn "$@"; }
# The flights label propagation uses (campus-6 exists: the OS0 statistics flight), and a
# tilted drive through the campus world of seed 6 for the virtual scans.
[ -f "$data/flights/disaster-5/sequence.yaml" ] || q simulate --world disaster --seed 5 --duration 30 --no-gt-map --out "$data/flights/disaster-5"
[ -f "$out/drive-tilt-c6/sequence.yaml" ] || q simulate --world campus --seed 6 --drive --lidar-tilt 30 --duration 30 --no-gt-map --out "$out/drive-tilt-c6"
[ -f "$out/pseudo/sequences/00/poses.txt" ] || q labelprop --sequence "$data/flights/campus-6" --out "$out/pseudo" --id 00 > "$out/pseudo-00.md"
[ -f "$out/pseudo/sequences/01/poses.txt" ] || q labelprop --sequence "$data/flights/disaster-5" --out "$out/pseudo" --id 01 > "$out/pseudo-01.md"
[ -f "$out/virtual/sequences/00/poses.txt" ] || q virtual-scans --drive "$out/drive-tilt-c6" --target "$data/flights/campus-6" --out "$out/virtual" --every 2
model="$out/model"
[ -f "$model/best.pt" ] || q train --config config/train/labelprop_os0.yaml --init "$source_model" --out "$model" ${EPOCHS:+--epochs "$EPOCHS"}
{
  echo "| LiDAR-only, point-wise mIoU %, every 5th scan | campus-1 | disaster-1 |"
  echo "|---|---|---|"
  row() {  # name, model, extra eval-lidar arguments
    local name=$1 m=$2; shift 2
    local cells=""
    for f in campus-1 disaster-1; do
      q eval-lidar --model "$m" --data "$data/flights/$f" --every 5 --name "$name" --out "$out/eval/$name-$f" "$@" > /dev/null
      cells="$cells | $(sed -n 's/^| \*\*mean\*\* | \*\*\([0-9.]*\)\*\*.*/\1/p' "$out/eval/$name-$f/iou.md")"
    done
    echo "| $name$cells |"
  }
  row "source model, z + intensity statistics adapted" "$source_model" --norm "$data/os0_norm.yaml"
  row "after label propagation: the final weights (last.pt)" "$model/last.pt"
  row "after label propagation: best on the pseudo-labelled validation (best.pt)" "$model/best.pt"
} | tee "$out/summary.md"
