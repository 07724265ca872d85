#!/usr/bin/env bash
# The scenario suites' simulated flights over several seeds (world, flight and noise: the
# SEMFUSE_TEST_SEED of tests/test_utils/simulated_flight.hpp), to set the tests' floors from
# the spread of what they measure (docs/testing.md) and to check the paper's claims on each:
# every suite asserts them, so a seed on which one does not hold fails this script.
#   scripts/seed-sweep.sh [BUILD] [SEEDS...]     (default: build 1 2 3 4 5)
set -uo pipefail
build=${1:-build}
shift || true
seeds=("$@")
[ ${#seeds[@]} -gt 0 ] || seeds=(1 2 3 4 5)
out="$build/seed-sweep"
mkdir -p "$out"
suites=("$build/tests/test_pipeline --gtest_filter=Flight.*:ShortFlight.FastPlayback*:ShortFlight.AMissingCamera*:ShortFlight.AnUnreadable*"
        "$build/tests/test_workflows --gtest_filter=Flight.LabelPropagation*:Flight.RunAndEvaluate*")
failed=0
for seed in "${seeds[@]}"; do
  log="$out/seed-$seed.log"
  : > "$log"
  status=ok
  for suite in "${suites[@]}"; do
    SEMFUSE_TEST_SEED=$seed $suite >> "$log" 2>&1 || status=FAILED
  done
  [ "$status" = ok ] || failed=1
  echo "== seed $seed: $status ($log)"
  grep -E "mIoU|flips" "$log" | sed 's/^/   /'
done
exit $failed
