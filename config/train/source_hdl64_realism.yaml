# The source network of the committed real_labelprop_hdl64: config/train/source_hdl64_real.yaml
# (read it for the recipe: beams as rows, ranked intensity, grass labelled terrain, ground
# relief, tilt, 5 epochs) on drives made with the simulator's lidar_realism as well: car
# shapes, foliage, glass, paint, mixed pixels, remission calibrated per class on the real KITTI
# object frames, and far returns that read 0 as often as a real HDL-64E's (docs/lidar.md,
# "Simulator realism, measured"). On the real SemanticKITTI scans 12.8 % (04) and 13.8 % (01)
# mIoU against source_hdl64_real's 9.6 and 10.0, without a real label.
# Data: GRASS_CLASS=terrain GROUND_RELIEF=true LIDAR_REALISM=true scripts/make-lidar-data.sh data/lidar-realism
# (the committed weights were trained on drives made before the lane fix of December 25; the
# script now makes other drives, on which this recipe measured 12.5 / 10.6 %: docs/lidar.md)
#   semfuse train --config config/train/source_hdl64_realism.yaml --out models/lidar/source_hdl64_realism   (9.5 min)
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
  - {root: data/lidar-realism/source, sequences: ["00", "01", "02", "03", "04"], every: 3}
val:
  - {root: data/lidar-realism/source, sequences: ["05"], every: 10}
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
