# FastestDet (anchor-free, single scale) trained on COCO, ONNX through OpenCV DNN: the RGB
# object detector (paper Sec. 3.2). Street classes map into semfuse15 by the 'coco' table.
task: detection
model: ../shared/models/fastestdet/FastestDet.onnx
input: {width: 352, height: 352, resize: stretch, scale: 0.00392156862745098, rgb: true}
labels: coco
classes: 80
decoder: fastestdet
score_threshold: 0.5
nms_threshold: 0.45
