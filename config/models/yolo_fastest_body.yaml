# Yolo-Fastest 1.1, person only (Darknet, through OpenCV DNN). Trained on RGB images: it
# stands in for a thermal-trained person detector on AGC-normalised thermal images, as no
# thermal weights are available here (docs/perception.md).
task: detection
model: ../shared/models/yolo_fastest_body/yolo-fastest-1.1_body.cfg
weights: ../shared/models/yolo_fastest_body/yolo-fastest-1.1_body.weights
format: darknet
input: {width: 320, height: 320, resize: stretch, scale: 0.00392156862745098, rgb: true}
labels: body
classes: 1
decoder: yolo
score_threshold: 0.3
nms_threshold: 0.45
