# A tiny training run for the CLI tests: scripts/make-lidar-data.sh DIR tiny, run in DIR.
model: {width: 0.25, dropout: 0.2}
input:
  projection: {width: 512, height: 64, fov_up_deg: 2.0, fov_down_deg: 24.9, max_range_m: 120}
  norm: auto
train: [{root: source, sequences: ["00", "01", "02", "03", "04"], every: 2}]
val: [{root: source, sequences: ["05"], every: 5}]
epochs: 2
batch_size: 4
threads: 0  # SEMFUSE_TORCH_THREADS (the tests set 1), else all cores
