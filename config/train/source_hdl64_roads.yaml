# source_hdl64_realism's recipe (read config/train/source_hdl64_realism.yaml and
# source_hdl64_real.yaml) on drives whose roads vary: each drive's world has its own road and
# sidewalk widths (roads 8 to 20 m, sidewalks 1 to 4 m) and the car its own lane on it (2 to
# 7 m right of the centre line), where every earlier source network saw 8 m roads, 3 m
# sidewalks and a lane 2 m right (docs/lidar.md, "Roads of every width").
# Data: GRASS_CLASS=terrain GROUND_RELIEF=true LIDAR_REALISM=true VARIED_ROADS=true scripts/make-lidar-data.sh data/lidar-roads
#   semfuse train --config config/train/source_hdl64_roads.yaml --out models/lidar/source_hdl64_roads
model:
  width: 0.25
  dropout: 0.2
  channels: [range, x, y, z, intensity]
input:
  # The simulated HDL-64E's 64 beams (sim::LidarModel::hdl64e), 512 columns (a quarter of its 2048).
  projection:
    width: 512
    max_range_m: 120
    beam_elevations_deg: [2.0000, 1.6668, 1.3335, 1.0003, 0.6671, 0.3339, 0.0006, -0.3326, -0.6658, -0.9990, -1.3323, -1.6655, -1.9987, -2.3319, -2.6652, -2.9984, -3.3316, -3.6648, -3.9981, -4.3313, -4.6645, -4.9977, -5.3310, -5.6642, -5.9974, -6.3306, -6.6639, -6.9971, -7.3303, -7.6635, -7.9968, -8.3300, -8.8300, -9.3484, -9.8668, -10.3852, -10.9035, -11.4219, -11.9403, -12.4587, -12.9771, -13.4955, -14.0139, -14.5323, -15.0506, -15.5690, -16.0874, -16.6058, -17.1242, -17.6426, -18.1610, -18.6794, -19.1977, -19.7161, -20.2345, -20.7529, -21.2713, -21.7897, -22.3081, -22.8265, -23.3448, -23.8632, -24.3816, -24.9000]
  subsample: 1
  rows: ring
  intensity: rank
  norm: auto
train:
  - {root: data/lidar-roads/source, sequences: ["00", "01", "02", "03", "04"], every: 3}
val:
  - {root: data/lidar-roads/source, sequences: ["05"], every: 10}
epochs: 5
batch_size: 8
optimizer: adam
learning_rate: 0.003
warmup_epochs: 0.5
weight_decay: 0.0001
seed: 1
threads: 2
augment: {rotation_deg: 180, flip_probability: 0.5, translate_xy_m: 0.5, translate_z_m: 0.1, scale: 0.05, dropout_max: 0.1,
          tilt_deg: 3}
