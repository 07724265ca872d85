# The source-domain LiDAR network of config/train/source_hdl64.yaml at width 0.5 instead of
# 0.25, all else the same: issue 23's test of whether the width-0.25 network underfits the
# camera-map pseudo-labels (docs/results.md). Not a committed model; its output is the
# experiment's --source-model.
#   semfuse train --config config/train/source_hdl64_w05.yaml --out data/models/source_hdl64_w05
model:
  width: 0.5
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
