# Retraining after label propagation (paper Sec. 3.5): the source drives, virtual OS0-128
# scans of a tilted drive (the Paris-CARLA-3D step) and pseudo-labelled UAV flights (the
# camera-only map), in comparable amounts; the target sensor's projection (the OS0-128's
# beam table, subsampled to 512x64); stronger augmentation. Fine-tuned from the source model.
# Batch 8 without accumulation: the paper's batch 64 is for its 40,000 scans. A first run
# with batch 64 (8 x 8) on 750 of these scans made 12 optimizer steps an epoch and reached
# 17.2 / 13.7 % on the held-out flights after 6 epochs; this one, 990 scans, batch 8, 15
# epochs, 32.0 / 30.5 % (docs/labelprop.md; not a controlled comparison: data and epochs
# differ too). `accumulate: 8` gives the paper's batch.
#   scripts/labelprop-experiment.sh   (makes the data, then)
#   semfuse train --config config/train/labelprop_os0.yaml --init models/lidar/source_hdl64/best.pt \
#       --out models/lidar/labelprop_os0      (15 epochs, 26 min on the 2 cores)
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
  - {root: data/labelprop/virtual}                               # 150 scans
  - {root: data/labelprop/pseudo, sequences: ["00"]}              # campus-6: 300
  - {root: data/labelprop/pseudo, sequences: ["01"], last: 240}   # disaster-5: 240
val:
  - {root: data/labelprop/pseudo, sequences: ["01"], first: 240, every: 2}
epochs: 15
batch_size: 8
accumulate: 1
optimizer: adam
learning_rate: 0.002
warmup_epochs: 0.5
weight_decay: 0.0001
seed: 1
threads: 2
augment: {rotation_deg: 180, flip_probability: 0.5, translate_xy_m: 2.0, translate_z_m: 0.5, scale: 0.15, dropout_max: 0.2}
