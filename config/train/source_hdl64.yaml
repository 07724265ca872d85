# The source-domain LiDAR network: SalsaNext (width 0.25, the variant that runs in 23 ms
# at 512x64 on 2 cores) trained on simulated car drives with the HDL-64E-like sensor, the
# analogue of the paper's SemanticKITTI model. Data: scripts/make-lidar-data.sh data/lidar
#   semfuse train --config config/train/source_hdl64.yaml --out models/lidar/source_hdl64
model:
  width: 0.25
  dropout: 0.2
  channels: [range, x, y, z, intensity]
input:
  # As RangeNet++/SalsaNext project SemanticKITTI: an even grid over the HDL-64E's FoV
  # (+2 deg to -24.9 deg), 512 columns so that the image matches the OS0-128 subsampled 2x.
  projection: {width: 512, height: 64, fov_up_deg: 2.0, fov_down_deg: 24.9, max_range_m: 120}
  subsample: 1
  norm: auto
train:
  - {root: data/lidar/source, sequences: ["00", "01", "02", "03", "04"], every: 3}
val:
  - {root: data/lidar/source, sequences: ["05"], every: 10}
epochs: 20
batch_size: 8
optimizer: adam
learning_rate: 0.003
warmup_epochs: 0.5
weight_decay: 0.0001
seed: 1
threads: 2
augment: {rotation_deg: 180, flip_probability: 0.5, translate_xy_m: 0.5, translate_z_m: 0.1, scale: 0.05, dropout_max: 0.1}
