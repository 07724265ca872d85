#!/bin/bash
# The real networks on the real data of the shared folder: the four KITTI frames fused into
# their scans (kitti-frame's defaults: ESPNetv2 s = 2.0 at the focal-length rule's scale,
# 1131 / 721.5 = 1.57, and the tiled FastestDet), scored per ground-truth box, and persons in
# the thermal lab image. Floors a little under what docs/perception.md measures: car boxes'
# points labelled car pooled >= 88 % (measured 91.1 %) and >= 90 % as the mean over car
# boxes (95.0 %), pedestrians labelled person >= 85 % (90.0 %); camera points outside every
# box labelled car, pooled, <= 2.5 % (1.5 %; the issue's target is 3 %); the tiled
# detector's recall over the 11 scored boxes >= 80 % (10 of 11).
# Exit 77 (skipped) where the shared folder is absent, 1 (failed) when SEMFUSE_REQUIRE_SHARED=1
# (CI). The data come from the configured folder (ctest passes SEMFUSE_SHARED_DIR); the built-in
# model configs name their weights as ../shared/models, relative to the repository, which is
# where ctest runs this.
set -euo pipefail
semfuse=$1 out=$2 shared=${3:-../shared}
if [ ! -d "$shared/data/kitti_object_000008" ] || [ ! -d "$shared/models/espnetv2_cityscapes" ]; then
  if [ "${SEMFUSE_REQUIRE_SHARED:-0}" = 1 ]; then
    echo "$shared absent, and SEMFUSE_REQUIRE_SHARED=1: failed"
    exit 1
  fi
  echo "$shared absent: skipped"
  exit 77
fi
rm -rf "$out"
run_frame() {  # folder frame
  "$semfuse" kitti-frame --kitti "$shared/data/$1" --frame "$2" --out "$out/kitti-$2" > "$out.kitti-$2.log" 2>&1 || { cat "$out.kitti-$2.log"; exit 1; }
  for f in "$2"_overlay.png "$2"_cloud_labels.png "$2"_fused_label.png "$2"_cloud_fused.ply metrics.json report.md; do
    [ -f "$out/kitti-$2/$f" ] || { echo "missing $out/kitti-$2/$f"; exit 1; }
  done
}
run_frame kitti_object_000008 000008
for f in 000001 000003 000005; do run_frame kitti_object_more $f; done
/usr/bin/python3 - "$out" <<'PY'
import json, sys
out = sys.argv[1]
boxes, outside, outside_car = [], 0, 0
for f in ["000008", "000001", "000003", "000005"]:
    m = json.load(open(f"{out}/kitti-{f}/metrics.json"))
    boxes += [dict(b, frame=f) for b in m["boxes"]]
    outside += m["outside_points"]
    outside_car += m["outside_labelled_car"] * m["outside_points"]
def pooled(cls):
    n = sum(b["points"] for b in boxes if b["class"] == cls)
    return sum(b["labelled"] for b in boxes if b["class"] == cls) / n if n else float("nan")
cars = [b["labelled"] / b["points"] for b in boxes if b["class"] == "car" and b["points"] > 0]
checks = [("car boxes' points labelled car, pooled", pooled("car"), ">=", 0.88),
          ("car boxes' share labelled car, mean over boxes", sum(cars) / len(cars), ">=", 0.90),
          ("pedestrian boxes' points labelled person", pooled("person"), ">=", 0.85),
          ("camera points outside every box labelled car", outside_car / outside, "<=", 0.025)]
ok = True
for name, v, op, bound in checks:
    good = v >= bound if op == ">=" else v <= bound
    ok &= good
    print(f"{name}: {100 * v:.1f} % ({op} {100 * bound:g} %){'' if good else '  FAILED'}")
for cls in ["truck", "bicycle"]:
    print(f"{cls} boxes' points labelled right (reported): {100 * pooled(cls):.1f} %")
for lo, hi in [(0, 20), (20, 40), (40, 1000)]:
    sel = [b for b in boxes if lo <= b["distance_m"] < hi]
    print(f"detection recall (IoU >= 0.5), {lo}-{hi if hi < 1000 else ''} m: {sum(b['detected'] for b in sel)} of {len(sel)}")
recall = sum(b["detected"] for b in boxes) / len(boxes)
good = recall >= 0.8  # measured 10 of 11 with the tiled detector (8 of 11 untiled)
ok &= good
print(f"detection recall over all boxes: {100 * recall:.0f} % (>= 80 %){'' if good else '  FAILED'}")
sys.exit(0 if ok else 1)
PY
# The segmenter's scale by the focal-length rule, said in the report; a bad --image-scale is an
# error naming the value before any network loads.
grep -F "image scale 1.567 (auto)" "$out/kitti-000008/report.md"
/usr/bin/python3 -c "import json, sys; s = json.load(open(sys.argv[1]))['image_scale']; sys.exit(0 if abs(s - 1131 / 721.5377) < 1e-3 else 1)" "$out/kitti-000008/metrics.json"
if "$semfuse" kitti-frame --kitti "$shared/data/kitti_object_000008" --image-scale 1.5x --out "$out/bad-scale" > "$out.bad-scale.log" 2>&1; then
  echo "kitti-frame accepted --image-scale 1.5x"; exit 1
fi
grep -F "image_scale '1.5x' is not auto, config or a number in (0, 8]" "$out.bad-scale.log"
# A segmenter that stretches its input to a fixed size (ENet) keeps its config under "auto".
"$semfuse" kitti-frame --kitti "$shared/data/kitti_object_000008" --segmenter config/models/enet_cityscapes.yaml --out "$out/enet" > "$out.enet.log" 2>&1 || { cat "$out.enet.log"; exit 1; }
grep -F "image scale 1.000 (auto)" "$out/enet/report.md"
# semfuse info on a weights file: its tensors and the width its encoder fits.
"$semfuse" info "$shared/models/espnetv2_cityscapes/espnetv2_s_1.5_city_1024x512.pth" > "$out.info.log" 2>&1 || { cat "$out.info.log"; exit 1; }
grep -E "legacy torch.save state dict, 526 tensors" "$out.info.log"
grep -F "ESPNetv2 encoder of width s = 1.5" "$out.info.log"
# A weights file of another width than its config: a clear error naming the file and the tensor, exit non-zero.
sed "s/espnetv2_s_1.0_city/espnetv2_s_0.5_city/" config/models/espnetv2_s1.0.yaml > "$out/wrong_width.yaml"
sed -i "s|\.\./shared|$shared|" "$out/wrong_width.yaml"
if "$semfuse" kitti-frame --kitti "$shared/data/kitti_object_000008" --segmenter "$out/wrong_width.yaml" --out "$out/wrong" > "$out.wrong.log" 2>&1; then
  echo "a 0.5-width file under a 1.0-width config was accepted"; exit 1
fi
grep -F "espnetv2_s_0.5_city_1024x512.pth: tensor 'base_net.level1.conv.weight' is 16x3x3x3, ESPNetv2 at width s = 1 expects 32x3x3x3" "$out.wrong.log"
"$semfuse" thermal-detect --images "$shared/data/thermal_flir_jpeg/people_lab.jpg" --out "$out/thermal" > "$out.thermal.log" 2>&1 || { cat "$out.thermal.log"; exit 1; }
grep -E "people_lab.jpg: 240x240, [1-9][0-9]* person detections" "$out.thermal.log"
[ -f "$out/thermal/people_lab_detections.png" ]
# A real scan through segment without --model: the network for real scans, named, with its
# IoU table against the scan's labels; the same with a simulated sequence is an error.
k=$shared/data/semantickitti_seq04
"$semfuse" segment --input "$k/velodyne/000000.bin" --labels "$k/labels/000000.label" --out "$out/segment" > "$out.segment.log" 2>&1 || { cat "$out.segment.log"; exit 1; }
grep -F "model: models/lidar/real_labelprop_hdl64/best.pt (the default for real scans)" "$out.segment.log"
grep -F "rows from beams, intensity ranked in the scan" "$out.segment.log"
grep -E "^\| \*\*mean\*\* \| \*\*[0-9.]+\*\* \|" "$out.segment.log"
[ -f "$out/segment/000000_pred.png" ] && [ -f "$out/segment/000000_pred.ply" ]
# The range image of a real KITTI scan, and its 64 beams' elevations as measured.
"$semfuse" range-image --input "$shared/data/kitti_object_more/velodyne/000003.bin" --out "$out/range" > "$out.range.log" 2>&1 || { cat "$out.range.log"; exit 1; }
grep -F "000003: 113110 points, 2048x64 pixels" "$out.range.log"
grep -F "; 64 beams measured" "$out.range.log"
[ -f "$out/range/000003_range.png" ] && [ "$(wc -l < "$out/range/000003_beams.csv")" = 65 ]
/usr/bin/python3 -c "import csv, sys; r = list(csv.DictReader(open(sys.argv[1]))); m = [float(x['median_deg']) for x in r]; sys.exit(0 if all(a > b for a, b in zip(m, m[1:])) and 1 < m[0] < 4 and -26 < m[-1] < -22 else 1)" "$out/range/000003_beams.csv"
# Label propagation on real data: one frame's camera pseudo-labels as a training set; a frame
# that is not there is an error naming its file, and nothing is left half-written.
"$semfuse" kitti-labelprop --frames "$shared/data/kitti_object_more/000003" --out "$out/pseudo" > "$out.pseudo.log" 2>&1 || { cat "$out.pseudo.log"; exit 1; }
grep -E "^\| 0 \| .*000003\` \| 113110 \|" "$out.pseudo.log"
[ -f "$out/pseudo/sequences/00/velodyne/000000.bin" ] && [ -f "$out/pseudo/sequences/00/labels/000000.label" ] && [ -f "$out/pseudo/kitti_labelprop.json" ]
if "$semfuse" kitti-labelprop --frames "$shared/data/kitti_object_more/999999" --out "$out/pseudo-bad" > "$out.pseudo-bad.log" 2>&1; then
  echo "kitti-labelprop accepted a missing frame"; exit 1
fi
grep -F "999999.png" "$out.pseudo-bad.log"
[ ! -e "$out/pseudo-bad" ] || { echo "kitti-labelprop left $out/pseudo-bad behind"; exit 1; }
if "$semfuse" kitti-labelprop --frames "$shared/data/kitti_object_more/000003" --image-scale big --out "$out/pseudo-scale" > "$out.pseudo-scale.log" 2>&1; then
  echo "kitti-labelprop accepted --image-scale big"; exit 1
fi
grep -F "image_scale 'big' is not auto, config or a number in (0, 8]" "$out.pseudo-scale.log"
[ ! -e "$out/pseudo-scale" ] || { echo "kitti-labelprop left $out/pseudo-scale behind"; exit 1; }
echo "real data: kitti-frame, thermal-detect, segment and kitti-labelprop ok"
