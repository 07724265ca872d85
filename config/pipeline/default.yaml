# The pipeline's built-in defaults (semfuse run, semfuse demo), every key shown. A config
# file needs only the keys it changes; an unknown key is an error naming it.
# docs/pipeline.md explains each choice. A test checks that this file equals the defaults.
playback:
  mode: realtime        # realtime: events at their stamps, late inputs dropped; fast: nothing dropped, reproducible
  speed: 1              # real-time speed factor
  start_s: 0            # from this far into the sequence
  duration_s: 0         # this long (0: to the end)
lidar:
  stream: ""            # LiDAR stream name ("": the first)
  backend: sim          # sim: the simulator's LiDAR error model; network: the LiDAR network
  model: ""             # the network's checkpoint or TorchScript file (backend network)
  norm: ""              # the sensor's input statistics (semfuse lidar-stats), optional
  adapt: z,intensity    # channels whose statistics `norm` replaces (paper Sec. 3.2)
  torch_threads: 1      # LibTorch threads: the other stages need the second core
  knn: false            # RangeNet++'s kNN vote in the back-projection to the points
  rate_hz: 0            # LiDAR segmentation rate (0: every scan)
cameras:
  backend: sim          # sim: the simulator's camera error models; network: the models below
  segmenter: ""         # networks: segmentation model YAML (config/models/espnetv2_s1.0.yaml)
  detector: ""          # networks: RGB detection model YAML (config/models/fastestdet.yaml)
  thermal_detector: ""  # networks: thermal detection model YAML (config/models/yolo_fastest_body.yaml)
  rate_hz: 5            # camera perception rate (0: every frame)
  rates_hz: {}          # per camera, by name, e.g. {rgb_top: 10}
  image_scales: {}      # networks: the segmenter's input scale per camera, e.g. {rgb_top: 0.75} (default: the model's)
sync:
  max_frame_age_s: 0.25 # the oldest camera frame a scan or image may use
  queue_capacity: 2     # per stage input (drop-oldest in realtime playback)
threads:
  stage: 1              # TBB threads inside each stage
  camera_nice: 5        # camera threads yield to the LiDAR path when the cores are short
cloud_fusion:
  mode: fused           # fused, camera-only, lidar-only
  clustering: euclidean # euclidean (Eq. 5), depth-band, none
  min_depth_m: 0.3
  seed_quantile: 0.25
  tolerance_scale: 1.5  # s of Eq. 5
  depth_band_m: 1
image_fusion:
  enabled: true
  alpha_dynamic: 0.8    # Eq. 6
  alpha_static: 0.25
  max_relative_depth_error: 0.05
map:
  voxel_m: 0.25
  horizon_scans: 10
  horizon_mode: drop    # drop or fold
  crop_radius_m: 80     # voxels farther from the sensor go: a bounded map
  max_voxels: 1000000   # and at most this many (least recently observed go first)
