# The real image networks (docs/perception.md) instead of the simulator's error models, on
# the rendered images of a simulated sequence: ENet segmentation and FastestDet detection
# of the RGB images, Yolo-Fastest on the thermal images after AGC (an RGB-trained person
# detector standing in for a thermal-trained one). The models are in ../shared/models. ENet
# takes ~0.8 s a frame on two cores: run with --playback fast, or at a low camera rate.
#   semfuse run --sequence SEQ --config config/pipeline/real-image-models.yaml --playback fast --out OUT
cameras:
  backend: networks
  segmenter: config/models/enet_cityscapes.yaml
  detector: config/models/fastestdet.yaml
  thermal_detector: config/models/yolo_fastest_body.yaml
  rate_hz: 1
