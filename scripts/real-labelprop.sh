#!/usr/bin/env bash
# Label propagation on real data (paper Sec. 3.5; docs/lidar.md, "Label propagation from real
# camera images"): camera-only pseudo-labels of the real KITTI object frames' scans (ESPNetv2
# and FastestDet on their colour images), the network for real scans fine-tuned on them, and
# every arm measured on the real labelled SemanticKITTI scans (which no arm trains on).
# Arms (ARMS to choose; all by default). The real frames are F0 = 000008 (its scan cropped
# to the camera), F1 = 000001, F2 = 000003, F3 = 000005; "mix": 300 simulated scans beside
# 100 draws of the real ones (each real scan drawn 100 / frames times an epoch), "real":
# every real scan drawn 100 times, no simulated scans; 5 epochs unless said.
#   sim-only            mix without real scans: what the extra epochs do by themselves
#   frame-000008        F0, mix, confidence 0.8
#   frames-2            F0 F1, mix, 0.8
#   frames-4            F0-F3, mix, 0.8
#   frames-4-c0.5, frames-4-c0.95   the confidence threshold
#   frames-4-real-only  F0-F3, real, 0.8
#   real-only-c0.5      F0-F3, real, 0.5
#   frames-4-missing    frames-4 with scans drawn without their intensity (20 %) and without
#                       their beams (20 %), as a file lacking those fields gives them (the
#                       committed recipe, config/train/real_labelprop_hdl64.yaml)
#   frames-4-long       frames-4, 12 epochs
#   real-only-missing   frames-4-real-only with frames-4-missing's missing fields
#   self-training       real-only-missing again from INIT, on a second round of pseudo-labels:
#                       the points outside the camera labelled by real-only-missing's network
#                       where its probability reaches 0.8 (kitti-labelprop --lidar-model); in
#                       the held-out folds, by that fold's real-only-missing network
# Choosing among arms by the labelled scans would tune to them. LOO_ARMS are chosen among
# without them: each is trained again with one frame held out (F2, then F3), and scored by
# the agreement with that frame's own pseudo-labels (at 0.8), as a user without labels could.
# Usage: scripts/real-labelprop.sh [OUT]   (default out/real-labelprop; the mix arms need
#   data/lidar-realism from `GRASS_CLASS=terrain GROUND_RELIEF=true LIDAR_REALISM=true
#   scripts/make-lidar-data.sh data/lidar-realism`)
# INIT: the network fine-tuned (default the committed source_hdl64_realism); SIM_DATA: the
# simulated drives of the mix arms (default data/lidar-realism/source). The committed
# real_labelprop_hdl64 is the arm frames-4-missing with these defaults; docs/lidar.md's first
# tables were made with INIT=models/lidar/source_hdl64_real/best.pt SIM_DATA=data/lidar-real/source.
# VIEWS: eval-lidar's --views (test-time augmentation; default 1). CONFIG: the training recipe the
# arms start from (default config/train/real_labelprop_hdl64.yaml; its input must be INIT's).
# About 4 minutes an arm and a fold on 2 cores. Writes OUT/summary.md (summary-vN.md with
# VIEWS=N) and OUT/loo.md.
set -euo pipefail
out=${1:-out/real-labelprop}
semfuse=${SEMFUSE:-build/apps/semfuse}
shared=${SHARED:-../shared}
init=${INIT:-models/lidar/source_hdl64_realism/best.pt}
sim_data=${SIM_DATA:-data/lidar-realism/source}  # the simulated drives of the "mix" arms
config=${CONFIG:-config/train/real_labelprop_hdl64.yaml}  # the recipe every arm edits (its data, epochs, augmentation)
arms=${ARMS:-sim-only frame-000008 frames-2 frames-4 frames-4-c0.5 frames-4-c0.95 frames-4-real-only real-only-c0.5 frames-4-missing frames-4-long real-only-missing self-training}
loo_arms=${LOO_ARMS-frames-4 frames-4-real-only real-only-c0.5 real-only-missing self-training}
views=${VIEWS:-1}  # eval-lidar --views: test-time augmentation of the measurement
[ -x "$semfuse" ] || { echo "real-labelprop: $semfuse not built (run make build)" >&2; exit 2; }
[ -d "$shared/data/kitti_object_more" ] || { echo "real-labelprop: $shared/data not found" >&2; exit 2; }
k=$shared/data
frame=("$k/kitti_object_000008/000008" "$k/kitti_object_more/000001" "$k/kitti_object_more/000003" "$k/kitti_object_more/000005")
mkdir -p "$out/pseudo"

# An arm's recipe: "FRAMES CONFIDENCE mix|real EPOCHS TEACHER AUGMENT-EXTRA" (FRAMES: indices,
# comma-separated, - for none; TEACHER: the arm whose network labels the points outside the
# camera, - for none).
missing="missing_intensity_probability: 0.2, missing_rings_probability: 0.2"
recipe() {
  case "$1" in
    sim-only) echo "- 0.8 mix 5 - -" ;;
    frame-000008) echo "0 0.8 mix 5 - -" ;;
    frames-2) echo "0,1 0.8 mix 5 - -" ;;
    frames-4) echo "0,1,2,3 0.8 mix 5 - -" ;;
    frames-4-c0.5) echo "0,1,2,3 0.5 mix 5 - -" ;;
    frames-4-c0.95) echo "0,1,2,3 0.95 mix 5 - -" ;;
    frames-4-real-only) echo "0,1,2,3 0.8 real 5 - -" ;;
    real-only-c0.5) echo "0,1,2,3 0.5 real 5 - -" ;;
    frames-4-missing) echo "0,1,2,3 0.8 mix 5 - $missing" ;;
    frames-4-long) echo "0,1,2,3 0.8 mix 12 - -" ;;
    real-only-missing) echo "0,1,2,3 0.8 real 5 - $missing" ;;
    self-training) echo "0,1,2,3 0.8 real 5 real-only-missing $missing" ;;
    *) echo "real-labelprop: unknown arm '$1'" >&2; return 2 ;;
  esac
}

# The pseudo-labelled frames FRAMES at CONFIDENCE, once: prints the dataset's folder. With
# TEACHER (a network), a self-training round: it labels the points outside the camera.
pseudo() {  # frames confidence [teacher-model teacher-tag]
  local dir="$out/pseudo/f${1//,/}-c$2${4:+-$4}" paths=() i teacher=()
  for i in ${1//,/ }; do paths+=("${frame[$i]}"); done
  [ -z "${3:-}" ] || teacher=(--lidar-model "$3")
  [ -f "$dir/kitti_labelprop.json" ] || "$semfuse" --log-level warn kitti-labelprop --frames "${paths[@]}" --min-confidence "$2" \
      "${teacher[@]}" --out "$dir" > "$dir.log" 2>&1
  echo "$dir"
}

# Writes DIR/train.yaml for a recipe, optionally holding frame HELD out as validation: the
# committed config with its training sources, epochs and augmentation replaced.
arm_config() {  # dir recipe-frames confidence mix epochs teacher extra [held]
  local dir=$1 frames=$2 conf=$3 mix=$4 epochs=$5 teacher=$6 extra=$7 held=${8:-} src="" val="" sim="" model=""
  if [ -n "$held" ]; then
    frames=$(echo ",$frames," | sed "s/,$held,/,/; s/^,//; s/,$//")
    val="val:\n  - {root: $(pseudo "$held" 0.8)}"
  fi
  if [ "$mix" = mix ] && [ ! -d "$sim_data" ]; then echo "real-labelprop: $sim_data missing (see the usage line)" >&2; return 2; fi
  [ "$mix" = mix ] && sim="  - {root: $sim_data, sequences: [\"00\", \"01\", \"02\", \"03\", \"04\"], scans: 300}"
  if [ "$frames" != - ]; then
    local n; n=$(echo "$frames" | tr ',' '\n' | wc -l)
    local repeat=100
    [ "$mix" = real ] || repeat=$(( 100 / n ))
    if [ "$teacher" != - ]; then  # the teacher arm's network, of the same fold
      model=$out/$teacher/model/best.pt
      [ -z "$held" ] || model=$out/loo/$teacher-hold$held/model/best.pt
      [ -f "$model" ] || { echo "real-labelprop: $model missing: run the arm $teacher${held:+ (and its held-out folds)} first" >&2; return 2; }
    fi
    src="  - {root: $(pseudo "$frames" "$conf" "$model" "${model:+$teacher${held:+-hold$held}}"), repeat: $repeat}"
  fi
  local aug="augment: {rotation_deg: 180, flip_probability: 0.5, translate_xy_m: 0.5, translate_z_m: 0.1, scale: 0.05, dropout_max: 0.1, tilt_deg: 3"
  [ "$extra" = - ] || aug="$aug, $extra"
  mkdir -p "$dir"
  awk -v src="$src" -v sim="$sim" -v val="$val" -v epochs="$epochs" -v aug="$aug}" '
    /^train:/ { print; if (sim != "") print sim; if (src != "") print src; if (val != "") print val; sources = 1; next }
    sources && /^  - / { next }
    { sources = 0 }
    /^epochs:/ { print "epochs: " epochs; next }
    /^augment:/ { print aug; next }
    { print }' "$config" > "$dir/train.yaml"
}

train() {  # dir
  [ -f "$1/model/best.pt" ] && return
  echo "real-labelprop: training $1" >&2
  "$semfuse" --log-level warn train --config "$1/train.yaml" --init "$init" --out "$1/model" > "$1/train.log" 2>&1
}

miou() { /usr/bin/python3 -c 'import json,sys; print("%.1f" % (100 * json.load(open(sys.argv[1]))[0]["miou"]))' "$1"; }
cls() { /usr/bin/python3 -c 'import json,sys; j=json.load(open(sys.argv[1]))[0]["iou"]; print(" | ".join("%.1f" % (100*j[c]) if c in j else "-" for c in sys.argv[2:]))' "$@"; }
ev=""; [ "$views" = 1 ] || ev="-v$views"  # the measurement's folder: eval-SEQ, eval-SEQ-vN with N views
evaluate() {  # model name
  for s in seq04 seq01; do
    [ -f "$out/$2/eval-$s$ev/metrics.json" ] || "$semfuse" --log-level warn eval-lidar --model "$1" --data "$shared/data/semantickitti_$s" \
        --encoding semantickitti --views "$views" --name "$2" --out "$out/$2/eval-$s$ev" > "$out/$2/eval-$s$ev.log"
  done
}

mkdir -p "$out/committed"
evaluate "$init" committed
for arm in $arms; do
  read -r frames conf mix epochs teacher extra <<< "$(recipe "$arm")"
  arm_config "$out/$arm" "$frames" "$conf" "$mix" "$epochs" "$teacher" "$extra"
  train "$out/$arm"
  evaluate "$out/$arm/model/best.pt" "$arm"
done

{
  echo "| arm | seq 04 mIoU % | seq 01 mIoU % | 04: road | sidewalk | building | vegetation | terrain | car |"
  echo "|---|---|---|---|---|---|---|---|---|"
  for arm in committed $arms; do
    m=$out/$arm/eval-seq04$ev/metrics.json
    echo "| $arm | $(miou "$m") | $(miou "$out/$arm/eval-seq01$ev/metrics.json") | $(cls "$m" road sidewalk building vegetation terrain car) |"
  done
} | tee "$out/summary$ev.md"

[ -n "$loo_arms" ] || exit 0
last_val() { /usr/bin/python3 -c 'import csv,sys; r=list(csv.DictReader(open(sys.argv[1]))); print("%.1f" % (100 * float(r[-1]["val_miou"])))' "$1"; }
{
  echo "| arm | held out 000003: its pseudo-labels' mIoU % (last epoch) | held out 000005 | mean |"
  echo "|---|---|---|---|"
  for arm in $loo_arms; do
    read -r frames conf mix epochs teacher extra <<< "$(recipe "$arm")"
    row="| $arm |" sum=0
    for held in 2 3; do
      arm_config "$out/loo/$arm-hold$held" "$frames" "$conf" "$mix" "$epochs" "$teacher" "$extra" "$held"
      train "$out/loo/$arm-hold$held"
      v=$(last_val "$out/loo/$arm-hold$held/model/train_log.csv")
      row="$row $v |" sum=$(/usr/bin/python3 -c "print($sum + $v)")
    done
    echo "$row $(/usr/bin/python3 -c "print('%.1f' % ($sum / 2))") |"
  done
} | tee "$out/loo.md"
