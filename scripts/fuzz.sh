#!/usr/bin/env bash
# Builds the libFuzzer targets with Debian's clang-16 (ASan + UBSan) in build-fuzz/ and runs
# each for SECONDS (default 600) from a seed corpus made here (MCAP files of @mcap/core's
# writer, ROS 1 bags of Debian's rosbag, the Ouster recordings in ../shared when present).
# Prints per target the runs, the corpus size and whether it crashed; exits non-zero on a
# crash, leaving the crashing input in build-fuzz/crashes/.
#   scripts/fuzz.sh [SECONDS] [TARGET ...]
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-600}
shift || true
targets=("$@")
[ ${#targets[@]} -eq 0 ] && targets=(fuzz_mcap fuzz_ros1_bag fuzz_ouster)
build=${FUZZ_BUILD:-build-fuzz}
jobs=$(nproc)

if [ ! -f "$build/CMakeCache.txt" ]; then
  cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER=clang++-16 -DSEMFUSE_FUZZ=ON \
    -DSEMFUSE_BUILD_TESTS=OFF -DSEMFUSE_BUILD_BENCH=OFF >/dev/null
fi
cmake --build "$build" -j"$jobs" --target "${targets[@]}"

seeds="$build/seeds"
if [ ! -d "$seeds" ]; then
  mkdir -p "$seeds"/{fuzz_mcap,fuzz_ros1_bag,fuzz_ouster}
  if [ -d tests/mcap_node/node_modules ]; then node tests/mcap_node/write.mjs "$seeds/fuzz_mcap"; fi
  for c in none bz2 lz4; do /usr/bin/python3 tests/io/write_ros1_bag.py "$seeds/fuzz_ros1_bag/$c.bag" "$c" small; done
  for j in ../shared/data/ouster_more/*.json ../shared/data/ouster_os0_128/*.json; do
    [ -f "$j" ] && { printf '\x00'; cat "$j"; } > "$seeds/fuzz_ouster/meta_$(basename "$j")"
  done
  for p in ../shared/data/ouster_more/*.pcap; do
    [ -f "$p" ] && { printf '\x01'; head -c 60000 "$p"; } > "$seeds/fuzz_ouster/pcap_$(basename "$p")"
  done
  printf '\x02' > "$seeds/fuzz_ouster/packet"
fi

mkdir -p "$build/crashes"
status=0
for t in "${targets[@]}"; do
  corpus="$build/corpus/$t"
  mkdir -p "$corpus"
  log="$build/$t.log"
  if "$build/fuzz/$t" "$corpus" "$seeds/$t" -max_total_time="$seconds" -max_len=65536 -rss_limit_mb=2048 -timeout=20 \
       -artifact_prefix="$build/crashes/$t-" -print_final_stats=1 >"$log" 2>&1; then
    result="0 crashes"
  else
    result="CRASHED (see $log and $build/crashes/)"
    status=1
  fi
  runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo "?")
  echo "$t: ${seconds} s, $runs runs, corpus $(ls "$corpus" | wc -l) inputs, $result"
done
exit $status
