# The real networks for every sensor (docs/perception.md) instead of the simulator's error
# models: ESPNetv2 (s = 1.0) segmentation and FastestDet detection of both RGB images at 5 Hz,
# Yolo-Fastest on the thermal images after AGC (an RGB-trained person detector standing in for
# a thermal-trained one). With the LiDAR network (--lidar-model) it runs in real time on two
# cores: docs/pipeline.md has its stage table. The RGB images go into the segmenter at 0.6 of
# their size, the largest scale whose cost fits two cameras at 5 Hz beside the LiDAR network
# on two cores (docs/perception.md: how to choose width and scale). The models are in
# ../shared/models.
#   semfuse run --sequence SEQ --config config/pipeline/real-image-models.yaml --lidar-model models/lidar/labelprop_os0/last.ts --out OUT
cameras:
  backend: network
  segmenter: config/models/espnetv2_s1.0.yaml
  detector: config/models/fastestdet.yaml
  thermal_detector: config/models/yolo_fastest_body.yaml
  rate_hz: 5
  image_scales: {rgb_top: 0.6, rgb_bottom: 0.6}
