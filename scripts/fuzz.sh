#!/usr/bin/env bash
# Builds the libFuzzer targets with Debian's clang-16 (ASan + UBSan) in build-fuzz/ and runs
# each for SECONDS (default 600) from a seed corpus made here: MCAP files of @mcap/core's
# writer, ROS 1 bags of Debian's rosbag, the real files in ../shared (Ouster recordings,
# SemanticKITTI scans and labels, KITTI calib and label_2), the configs in config/, PLY, PCD
# and npz files written here. As many targets run at once as the machine has cores
# (FUZZ_JOBS to change).
# Prints per target the runs, the corpus size and whether it crashed; exits non-zero on a
# crash, leaving the crashing input in build-fuzz/crashes/.
#   scripts/fuzz.sh [SECONDS] [TARGET ...]
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-600}
shift || true
targets=("$@")
[ ${#targets[@]} -eq 0 ] && targets=(fuzz_mcap fuzz_ros1_bag fuzz_ouster fuzz_kitti fuzz_clouds fuzz_configs)
build=${FUZZ_BUILD:-build-fuzz}
jobs=$(nproc)

# Ninja: one graph for the six targets (CMake's Makefiles build them one after the other). A
# folder made by another generator loses its cache and is built anew (seeds and crashes stay).
grep -qs '^CMAKE_GENERATOR:INTERNAL=Ninja$' "$build/CMakeCache.txt" || rm -rf "$build/CMakeCache.txt" "$build/CMakeFiles"
if [ ! -f "$build/CMakeCache.txt" ]; then
  cmake -G Ninja -S . -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" \
    -DCMAKE_CXX_COMPILER=clang++-16 -DSEMFUSE_FUZZ=ON -DSEMFUSE_BUILD_TESTS=OFF -DSEMFUSE_BUILD_BENCH=OFF >/dev/null
fi
cmake --build "$build" -j"$jobs" --target "${targets[@]}"

seeds="$build/seeds"
if [ ! -f "$seeds/.complete" ]; then
  rm -rf "$seeds"
  mkdir -p "$seeds"/{fuzz_mcap,fuzz_ros1_bag,fuzz_ouster,fuzz_kitti,fuzz_clouds,fuzz_configs}
  if [ -d tests/mcap_node/node_modules ]; then node tests/mcap_node/write.mjs "$seeds/fuzz_mcap"; fi
  for c in none bz2 lz4; do /usr/bin/python3 tests/io/write_ros1_bag.py "$seeds/fuzz_ros1_bag/$c.bag" "$c" small; done
  seed() {  # target name selector file [bytes]
    [ -f "$4" ] || return 0
    { printf "\\x$(printf %02x "$3")"; head -c "${5:-60000}" "$4"; } > "$seeds/$1/$2"
  }
  shared=../shared/data
  for j in "$shared"/ouster_more/*.json "$shared"/ouster_os0_128/*.json; do seed fuzz_ouster "meta_$(basename "$j")" 0 "$j"; done
  for p in "$shared"/ouster_more/*.pcap; do seed fuzz_ouster "pcap_$(basename "$p")" 1 "$p"; done
  printf '\x02' > "$seeds/fuzz_ouster/packet"
  seed fuzz_kitti bin 0 "$shared/semantickitti_seq01/velodyne/000000.bin" 4096
  seed fuzz_kitti label 1 "$shared/semantickitti_seq01/labels/000000.label" 4096
  seed fuzz_kitti calib 2 "$shared/kitti_object_000008/calib/000008.txt"
  seed fuzz_kitti label_2 3 "$shared/kitti_object_000008/label_2/000008.txt"
  printf '\x041 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 0.5 0 1 0 0 0 0 1 0\n' > "$seeds/fuzz_kitti/poses"
  printf '\x050.0\n0.1\n0.2\n' > "$seeds/fuzz_kitti/times"
  printf '\x00ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nproperty uchar label\nend_header\n0 0 0 1\n1 2 3 4\n' \
    > "$seeds/fuzz_clouds/ascii.ply"
  printf '\x01# .PCD v0.7\nVERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\nWIDTH 2\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2\nDATA ascii\n0 0 0 1\n1 2 3 4\n' \
    > "$seeds/fuzz_clouds/ascii.pcd"
  /usr/bin/python3 -c "
import io, numpy as np, sys
b = io.BytesIO(); np.savez(b, cells=np.arange(12, dtype=np.int32).reshape(4, 3), labels=np.arange(4, dtype=np.uint8))
open(sys.argv[1], 'wb').write(b'\\x02' + b.getvalue())
b = io.BytesIO(); np.savez_compressed(b, x=np.linspace(0, 1, 50, dtype=np.float32))
open(sys.argv[2], 'wb').write(b'\\x02' + b.getvalue())" "$seeds/fuzz_clouds/stored.npz" "$seeds/fuzz_clouds/deflated.npz"
  seed fuzz_configs labels.yaml 1 config/labels/semfuse15.yaml
  seed fuzz_configs topics.yaml 2 config/bags/ouster_realsense.yaml
  printf '\x00format_version: 1\nname: s\nlabel_space: semfuse15\nlidars: []\ncameras: []\n' > "$seeds/fuzz_configs/manifest.yaml"
  printf '\x03SEMFMAP\n\x01\x00\x00\x00' > "$seeds/fuzz_configs/map.sfmap"
  for p in config/pipeline/*.yaml tests/data/pipeline_bad_key.yaml; do seed fuzz_configs "pipeline_$(basename "$p")" 4 "$p"; done
  seed fuzz_configs world_bad.yaml 5 tests/data/bad_world.yaml
  printf '\x05preset: campus\nseed: 3\nsize_m: 120\npersons: 12\n' > "$seeds/fuzz_configs/world.yaml"
  touch "$seeds/.complete"
fi

mkdir -p "$build/crashes"
run_target() {  # target: fuzz it; its summary line in $build/$t.result
  local t=$1 corpus="$build/corpus/$1" log="$build/$1.log" result runs
  mkdir -p "$corpus"
  if "$build/fuzz/$t" "$corpus" "$seeds/$t" -max_total_time="$seconds" -max_len=65536 -rss_limit_mb=2048 -timeout=20 \
       -artifact_prefix="$build/crashes/$t-" -print_final_stats=1 >"$log" 2>&1; then
    result="0 crashes"
  else
    result="CRASHED (see $log and $build/crashes/)"
  fi
  runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo "?")
  echo "$t: ${seconds} s, $runs runs, corpus $(ls "$corpus" | wc -l) inputs, $result" > "$build/$t.result"
}
parallel=${FUZZ_JOBS:-$jobs}
running=0
for t in "${targets[@]}"; do
  if [ "$running" -ge "$parallel" ]; then
    wait -n || true  # one target done: its slot is free
    running=$((running - 1))
  fi
  run_target "$t" &
  running=$((running + 1))
done
wait
status=0
for t in "${targets[@]}"; do
  cat "$build/$t.result"
  grep -q "0 crashes" "$build/$t.result" || status=1
done
exit $status
