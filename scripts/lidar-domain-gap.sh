#!/usr/bin/env bash
# The domain gap of a source-trained LiDAR model (the analogue of the paper's Table 3, rows
# 1-2): point-wise mIoU on the source domain's validation drive and on the simulated UAV
# OS0-128 flights, with the source statistics and with the OS0-128's adapted z and
# intensity statistics (and, for reference, all five channels adapted).
# Usage: scripts/lidar-domain-gap.sh [MODEL] [DATA] [OUT]
#   defaults: models/lidar/source_hdl64/best.pt data/lidar (scripts/make-lidar-data.sh) out/domain-gap
set -euo pipefail
model=${1:-models/lidar/source_hdl64/best.pt}
data=${2:-data/lidar}
out=${3:-out/domain-gap}
semfuse=${SEMFUSE:-build/apps/semfuse}
every=${EVERY:-5}
mkdir -p "$out"
run() {  # name, then eval-lidar arguments
  local name=$1; shift
  "$semfuse" --log-level warn eval-lidar --model "$model" --every "$every" --name "$name" --out "$out/$name" "$@" \
    > "$out/$name.log" 2> /dev/null
  printf '| %s | %s |\n' "$name" "$(sed -n 's/^| \*\*mean\*\* | \*\*\([0-9.]*\)\*\*.*/\1/p' "$out/$name/iou.md")"
}
{
  echo "| evaluation (point-wise, every ${every}th scan) | mIoU % |"
  echo "|---|---|"
  run source-val --data "$data/source" --sequences 05
  for f in campus-1 disaster-1; do
    run "uav-$f" --data "$data/flights/$f"
    run "uav-$f-adapted-z-intensity" --data "$data/flights/$f" --norm "$data/os0_norm.yaml"
    run "uav-$f-adapted-all" --data "$data/flights/$f" --norm "$data/os0_norm.yaml" --adapt range,x,y,z,intensity
  done
} | tee "$out/summary.md"
