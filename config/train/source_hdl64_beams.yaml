# The source-domain LiDAR network for real HDL-64E scans: as source_hdl64.yaml (SalsaNext
# width 0.25 on the simulated car drives), but the range image's rows are the sensor's
# beams (`rows: ring`, the HDL-64E's beam table) instead of an even grid over its FoV. A
# real HDL-64E's lasers sit at offsets and its car rides tilted, so one beam's elevations
# scatter over two rows of the grid and leave wavy empty rows the simulator never has; by
# beam, both are 64 full rows. A real KITTI .bin gives its beams by its point order
# (io::recoverRingsFromOrder). Tilt and intensity-gain randomisation stand in for the real
# car's pose and the real sensor's remission calibration. Data: scripts/make-lidar-data.sh
#   semfuse train --config config/train/source_hdl64_beams.yaml --out models/lidar/source_hdl64_beams
model:
  width: 0.25
  dropout: 0.2
  channels: [range, x, y, z, intensity]
input:
  # The simulated HDL-64E's 64 beams at 512 columns (a quarter of its 2048).
  projection: {sequence: data/lidar/sim/drive-campus-2, width: 512, max_range_m: 120}
  subsample: 1
  rows: ring
  norm: auto
train:
  - {root: data/lidar/source, sequences: ["00", "01", "02", "03", "04"], every: 3}
val:
  - {root: data/lidar/source, sequences: ["05"], every: 10}
epochs: 12
batch_size: 8
optimizer: adam
learning_rate: 0.003
warmup_epochs: 0.5
weight_decay: 0.0001
seed: 1
threads: 2
augment: {rotation_deg: 180, flip_probability: 0.5, translate_xy_m: 0.5, translate_z_m: 0.1, scale: 0.05, dropout_max: 0.1,
          tilt_deg: 3, intensity_gain: 0.5}
