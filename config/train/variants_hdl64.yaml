# The width variants on one small, equal budget (300 source scans, 5 epochs), for the
# accuracy-vs-speed table in docs/lidar.md:
#   for w in 0.25 0.5 1; do semfuse train --config config/train/variants_hdl64.yaml --width $w --out models/lidar/variants/w$w; done
model: {width: 0.25, dropout: 0.2}
input:
  projection: {width: 512, height: 64, fov_up_deg: 2.0, fov_down_deg: 24.9, max_range_m: 120}
  norm: auto
train:
  - {root: data/lidar/source, sequences: ["00", "01", "02", "03", "04"], every: 10}
val:
  - {root: data/lidar/source, sequences: ["05"], every: 10}
epochs: 5
batch_size: 8
optimizer: adam
learning_rate: 0.003
warmup_epochs: 0.5
seed: 1
threads: 2
