#!/usr/bin/env bash
# The analogue of the paper's Table 2: CPU load and output rates of the online pipeline with
# different module combinations, in real-time playback of one flight, each configuration run
# once after the other on the same machine.
# Usage: scripts/pipeline-table2.sh [SEQUENCE] [OUT]
#   defaults: demo-out/campus-10s (make demo), out/table2; LIDAR_MODEL and LIDAR_NORM choose
#   the network (default: the committed source model and demo-out/os0_norm.yaml).
set -euo pipefail
seq=${1:-demo-out/campus-10s}
out=${2:-out/table2}
semfuse=${SEMFUSE:-build/apps/semfuse}
model=${LIDAR_MODEL:-models/lidar/source_hdl64/best.pt}
norm=${LIDAR_NORM:-demo-out/os0_norm.yaml}
mkdir -p "$out"
run() {  # name, description, then semfuse run arguments
  local name=$1 what=$2; shift 2
  "$semfuse" --log-level warn run --sequence "$seq" --out "$out/$name" --clouds-every 0 --images-every 0 "$@" \
    > "$out/$name.log" 2> /dev/null
  local line
  line=$(grep '^LiDAR output' "$out/$name.log")
  local cloud image cpu mem drops
  cloud=$(sed -n 's/^LiDAR output \([0-9.]*\) Hz.*/\1/p' <<< "$line")
  image=$(sed -n 's/.*images \([0-9.]*\) Hz per camera.*/\1/p' <<< "$line")
  cpu=$(sed -n 's/.*CPU load \([0-9.]*\) %.*/\1/p' <<< "$line")
  mem=$(sed -n 's/.*peak memory \([0-9]*\) MiB.*/\1/p' <<< "$line")
  drops=$(awk -F, 'NR > 1 { d += $4 } END { print d }' "$out/$name/timing.csv")
  printf '| %s | %s %% | %s Hz | %s Hz | %s | %s MiB |\n' "$what" "$cpu" "$image" "$cloud" "$drops" "$mem"
}
net=(--lidar-model "$model" --lidar-norm "$norm")
{
  echo "| modules (real-time playback of $seq) | CPU load | image output (per RGB-D camera) | cloud output | inputs dropped | peak memory |"
  echo "|---|---|---|---|---|---|"
  run sim-lidar "simulated LiDAR model, cameras at 5 Hz, cloud + image fusion, mapping"
  run no-image-fusion "LiDAR network, cameras at 5 Hz, cloud fusion, mapping (no image fusion)" "${net[@]}" \
    --config config/pipeline/no-image-fusion.yaml
  run default "LiDAR network, cameras at 5 Hz, cloud + image fusion, mapping (the default)" "${net[@]}"
  run cameras-10hz "LiDAR network, cameras at 10 Hz, cloud + image fusion, mapping" "${net[@]}" \
    --config config/pipeline/cameras-10hz.yaml
} | tee "$out/summary.md"
