# Retraining after label propagation (paper Sec. 3.5): the source drives, virtual OS0-128
# scans of a tilted drive (the Paris-CARLA-3D step) and pseudo-labelled UAV flights (the
# camera-only map), in comparable amounts; the target sensor's projection (the OS0-128's
# beam table, subsampled to 512x64); batch 64 through accumulation (8 x 8); stronger
# augmentation. Fine-tuned from the source model:
#   scripts/labelprop-experiment.sh   (makes the data, then)
#   semfuse train --config config/train/labelprop_os0.yaml --init models/lidar/source_hdl64/best.pt \
#       --out models/lidar/labelprop_os0
# Validation uses pseudo-labels of a held-back part of a flight: no ground truth of the
# target domain is used for training or model selection.
model:
  width: 0.25
  dropout: 0.2
  channels: [range, x, y, z, intensity]
input:
  projection: {sequence: data/lidar/flights/campus-6}
  subsample: 2
  norm: auto
train:
  - {root: data/lidar/source, sequences: ["00", "01", "02", "03", "04"], scans: 300}
  - {root: data/labelprop/virtual, scans: 300}
  - {root: data/labelprop/pseudo, sequences: ["00"], scans: 150}
  - {root: data/labelprop/pseudo, sequences: ["01"], last: 240, scans: 150}
val:
  - {root: data/labelprop/pseudo, sequences: ["01"], first: 240, every: 2}
epochs: 6
batch_size: 8
accumulate: 8
optimizer: adam
learning_rate: 0.002
warmup_epochs: 0.5
weight_decay: 0.0001
seed: 1
threads: 2
augment: {rotation_deg: 180, flip_probability: 0.5, translate_xy_m: 2.0, translate_z_m: 0.5, scale: 0.15, dropout_max: 0.2}
