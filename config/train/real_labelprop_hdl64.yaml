# Label propagation on real data (paper Sec. 3.5; docs/lidar.md, "Label propagation from real
# camera images"): the source network for real scans trained on realistic drives
# (source_hdl64_realism) fine-tuned on camera-only pseudo-labels of the four real KITTI object
# frames in ../shared/data, beside its own simulated drives. The committed
# models/lidar/real_labelprop_hdl64, `semfuse segment`'s default for a real scan file.
# - The real scans, each drawn 25 times an epoch and augmented anew each time (`repeat`),
#   beside 300 of the simulated drives' scans (the arm frames-4-missing of
#   scripts/real-labelprop.sh).
# - 20 % of the draws without their intensity and 20 % without their beams: a real file may
#   lack either (SemanticKITTI 01's sample has remission 0 and no beam order).
# - The paper's confidence threshold, 0.8.
# - No validation set: no real label may choose the checkpoint; the last epoch is kept.
# This recipe was chosen among the script's arms by holding real frames out and scoring the
# agreement with their own pseudo-labels (29.4 % against 17.3 for the real scans alone, which
# the drives without the realism's far zeros had held back), never by the labelled
# SemanticKITTI scans (on which it measures 14.9 and 13.8 %, the real scans alone 15.9 and 15.2).
#   semfuse kitti-labelprop --frames ../shared/data/kitti_object_000008/000008 \
#       ../shared/data/kitti_object_more/{000001,000003,000005} --out data/kitti-pseudo/c0.8
#   semfuse train --config config/train/real_labelprop_hdl64.yaml \
#       --init models/lidar/source_hdl64_realism/best.pt --out models/lidar/real_labelprop_hdl64   (4 min)
model:
  width: 0.25
  dropout: 0.2
  channels: [range, x, y, z, intensity]
input:
  # As source_hdl64_realism: the simulated HDL-64E's 64 beams, 512 columns.
  projection:
    width: 512
    max_range_m: 120
    beam_elevations_deg: [2.0000, 1.6668, 1.3335, 1.0003, 0.6671, 0.3339, 0.0006, -0.3326, -0.6658, -0.9990, -1.3323, -1.6655, -1.9987, -2.3319, -2.6652, -2.9984, -3.3316, -3.6648, -3.9981, -4.3313, -4.6645, -4.9977, -5.3310, -5.6642, -5.9974, -6.3306, -6.6639, -6.9971, -7.3303, -7.6635, -7.9968, -8.3300, -8.8300, -9.3484, -9.8668, -10.3852, -10.9035, -11.4219, -11.9403, -12.4587, -12.9771, -13.4955, -14.0139, -14.5323, -15.0506, -15.5690, -16.0874, -16.6058, -17.1242, -17.6426, -18.1610, -18.6794, -19.1977, -19.7161, -20.2345, -20.7529, -21.2713, -21.7897, -22.3081, -22.8265, -23.3448, -23.8632, -24.3816, -24.9000]
  subsample: 1
  rows: ring
  intensity: rank
  norm: auto
train:
  - {root: data/lidar-realism/source, sequences: ["00", "01", "02", "03", "04"], scans: 300}
  - {root: data/kitti-pseudo/c0.8, repeat: 25}
epochs: 5
batch_size: 8
optimizer: adam
learning_rate: 0.001
warmup_epochs: 0.5
weight_decay: 0.0001
seed: 1
threads: 2
augment: {rotation_deg: 180, flip_probability: 0.5, translate_xy_m: 0.5, translate_z_m: 0.1, scale: 0.05, dropout_max: 0.1, tilt_deg: 3, missing_intensity_probability: 0.2, missing_rings_probability: 0.2}
