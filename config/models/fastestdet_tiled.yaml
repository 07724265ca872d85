# FastestDet (config/models/fastestdet.yaml) on the whole image and on overlapping square
# tiles of the image's short side, merged by NMS across tiles: distant objects keep several
# times more pixels in the detector's 352 x 352 input (docs/perception.md: recall by
# distance on the KITTI frames). About (1 + tiles) times the cost: 6 passes on a KITTI frame.
task: detection
model: ../shared/models/fastestdet/FastestDet.onnx
input: {width: 352, height: 352, resize: stretch, scale: 0.00392156862745098, rgb: true}
labels: coco
classes: 80
decoder: fastestdet
score_threshold: 0.5
nms_threshold: 0.45
tiling: {enabled: true, overlap: 0.25, full_image: true}
