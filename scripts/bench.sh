#!/usr/bin/env bash
# Runs every benchmark with repetitions and prints medians (and their spread). Shared machines
# are noisy: read the ratios to the baselines measured in the same run.
set -euo pipefail
cd "$(dirname "$0")/.."
cmake --preset release >/dev/null
cmake --build --preset release -j "$(nproc)"
reps=${BENCH_REPETITIONS:-5}
for b in build/release/tests/bench/bench_*; do
  [[ -x "$b" ]] || continue
  echo "== $(basename "$b")"
  "$b" --benchmark_repetitions="$reps" --benchmark_report_aggregates_only=true \
       --benchmark_display_aggregates_only=true "$@" 2>&1 | grep -E '_(median|cv) |^Benchmark|^-' || true
done
