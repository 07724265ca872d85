#!/usr/bin/env bash
# Simulated data for the LiDAR network (docs/lidar.md):
#   OUT/source/      the source domain: car drives with the HDL-64E-like sensor over several
#                    worlds and seeds, in the SemanticKITTI layout (sequences 00-04 train,
#                    05 validation: a world seed the training never saw)
#   OUT/flights/     the target domain: UAV flights with the Ouster OS0-128 (semfuse sequences)
#   OUT/os0_norm.yaml  adapted input statistics of the OS0-128 (semfuse lidar-stats, no labels)
# Usage: scripts/make-lidar-data.sh [OUT] [full|tiny]     (default: data/lidar full)
# GRASS_CLASS=terrain labels the worlds' lawns terrain, as Cityscapes and SemanticKITTI do
# (the presets label them vegetation), GROUND_RELIEF=true gives the ground curbs and uneven
# grass and terrain (the presets' is flat): with both, the data of the network for real scans.
# LIDAR_REALISM=true adds WorldConfig::lidar_realism (foliage, glass, paint, mixed pixels,
# remission steps); with it, REMISSION_VARIATION=true adds WorldConfig::remission_variation
# (the remission spread over each surface as on the real frames).
# VARIED_ROADS=true gives each drive's world its own road and sidewalk widths (roads 8 to
# 20 m: two lanes to a highway's four and shoulders; sidewalks 1 to 4 m) and the car a lane on
# it (2 to 7 m right of the centre line), where the presets' roads are all 8 m with 3 m
# sidewalks and the car 2 m right. Both measured on the real scans and not kept (docs/lidar.md).
# Deterministic: the same command writes the same data. full: ~9 GB, a few minutes.
set -euo pipefail
out=${1:-data/lidar}
size=${2:-full}
semfuse=${SEMFUSE:-build/apps/semfuse}
case "$size" in
  full) drive_s=60; val_s=30; flight_s=30 ;;
  tiny) drive_s=1; val_s=1; flight_s=1 ;;
  *) echo "make-lidar-data: size '$size' is not full or tiny" >&2; exit 2 ;;
esac
[ -x "$semfuse" ] || { echo "make-lidar-data: $semfuse not built (run make build)" >&2; exit 2; }
grass=${GRASS_CLASS:-vegetation} relief=${GROUND_RELIEF:-false} realism=${LIDAR_REALISM:-false} roads=${VARIED_ROADS:-false}
variation=${REMISSION_VARIATION:-false}
for flag in "VARIED_ROADS=$roads" "REMISSION_VARIATION=$variation"; do
  case "${flag#*=}" in true|false) ;; *) echo "make-lidar-data: ${flag%%=*} '${flag#*=}' is not true or false" >&2; exit 2 ;; esac
done
mkdir -p "$out/sim"
world() {  # preset seed [road sidewalk]: the preset's name, or a world file with the grass class, relief, realism, widths
  if [ "$grass" = vegetation ] && [ "$relief" = false ] && [ "$realism" = false ] && [ "$variation" = false ] && [ -z "${3:-}" ]; then
    echo "$1"; return
  fi
  mkdir -p "$out/worlds"
  printf 'preset: %s\nseed: %s\ngrass_class: %s\nground_relief: %s\nlidar_realism: %s\n' "$1" "$2" "$grass" "$relief" "$realism" > "$out/worlds/$1-$2.yaml"
  [ "$variation" = false ] || printf 'remission_variation: %s\n' "$variation" >> "$out/worlds/$1-$2.yaml"
  [ -z "${3:-}" ] || printf 'road_width_m: %s\nsidewalk_width_m: %s\n' "$3" "$4" >> "$out/worlds/$1-$2.yaml"
  echo "$out/worlds/$1-$2.yaml"
}
drive() {  # world seed duration id road-width sidewalk-width lane-offset (the last three with VARIED_ROADS=true)
  local seq="$out/sim/drive-$1-$2" widths=() lane=()
  if [ "$roads" = true ]; then widths=("$5" "$6"); lane=(--lane-offset "$7"); fi
  [ -f "$seq/sequence.yaml" ] || "$semfuse" --log-level warn simulate --world "$(world "$1" "$2" "${widths[@]}")" --seed "$2" --drive \
      "${lane[@]}" --duration "$3" --no-gt-map --out "$seq"
  "$semfuse" --log-level warn export-kitti --sequence "$seq" --out "$out/source" --id "$4"
}
drive campus 2 "$drive_s" 00 8 3 2
drive campus 3 "$drive_s" 01 14 2 4.5
drive campus 4 "$drive_s" 02 20 4 7
drive disaster 2 "$drive_s" 03 12 1 3
drive disaster 3 "$drive_s" 04 17 1.5 5.5
drive campus 5 "$val_s" 05 11 2.5 3.5

flight() {  # world seed
  local seq="$out/flights/$1-$2"
  [ -f "$seq/sequence.yaml" ] || "$semfuse" --log-level warn simulate --world "$(world "$1" "$2")" --seed "$2" \
      --duration "$flight_s" --no-gt-map --out "$seq"
}
flight campus 1
flight disaster 1
# The OS0-128's statistics for the adapted normalisation: another flight, without labels.
flight campus 6
"$semfuse" --log-level warn lidar-stats --sequence "$out/flights/campus-6" --every 5 --subsample 2 --out "$out/os0_norm.yaml"
# Only the exported layout is needed for training; the drives' sequences can go.
rm -rf "$out/sim"
echo "make-lidar-data: $out ready"
