#!/usr/bin/env bash
# Checks the format, then builds and runs every test: the release build (warnings as errors)
# with all unit, CLI and integration tests; the unit tests again under ASan+UBSan; the network
# and integration tests under ThreadSanitizer (ctest label tsan); then each libFuzzer target for
# a short run. Needs `scripts/setup.sh --tests` first. Exits non-zero on the first failure.
#
#   scripts/test.sh                            everything
#   FUZZ_TOTAL_SECONDS=3600 scripts/test.sh    longer fuzz runs (the total, shared by the targets)
#   FUZZ_SECONDS=60 scripts/test.sh            a fixed time per fuzz target instead
#
# Time: the whole run must stay within 55 minutes on 2 cores (CI), mostly builds. The fuzzers
# share a fixed budget, FUZZ_TOTAL_SECONDS (default 300), split equally among the targets
# found, at least FUZZ_MIN_SECONDS (default 10) each: adding a fuzzer does not lengthen the
# run (until 30 targets, where the floor starts to count).
#
# A missing asset fails here instead of skipping (HANDCAST_REQUIRE_ASSETS=1, always, not only in
# CI): the npm packages, nats-server, draco_decoder, Blender, Chromium... are all installed by
# `scripts/setup.sh --tests`, which this script needs anyway, so a skip would only hide a broken
# set-up. The extra Leap recordings in ../shared/data are optional and still skip when absent.
# HANDCAST_REQUIRE_ASSETS=0 scripts/test.sh allows the skips.
set -euo pipefail
cd "$(dirname "$0")/.."
export HANDCAST_REQUIRE_ASSETS=${HANDCAST_REQUIRE_ASSETS:-1}
# The CMake build compiles through ccache when it is installed (scripts/setup.sh installs it): a
# bounded cache, and this run's own hit counts logged apart from the cache's lifetime totals.
export CCACHE_MAXSIZE=${CCACHE_MAXSIZE:-5G}
# Paths relative to the checkout, and no working directory in the hash (debug info), so that a
# clone in another folder (CI's) hits what an earlier run compiled.
export CCACHE_BASEDIR=${CCACHE_BASEDIR:-$PWD}
export CCACHE_NOHASHDIR=${CCACHE_NOHASHDIR:-true}
mkdir -p build
export CCACHE_STATSLOG=$PWD/build/ccache-stats.log
: >"$CCACHE_STATSLOG"
jobs=$(nproc)
fuzz_total_seconds=${FUZZ_TOTAL_SECONDS:-300}
fuzz_min_seconds=${FUZZ_MIN_SECONDS:-10}

# Steps: each one's wall-clock time is printed when it ends, and all of them in a table at the
# end (also when a step fails, marked so).
step_names=()
step_seconds=()
step_name=""
step_start=$SECONDS
mmss() { printf '%dm%02ds' $(($1 / 60)) $(($1 % 60)); }
end_step() {
  [[ -n "$step_name" ]] || return 0
  local seconds=$((SECONDS - step_start))
  step_names+=("$step_name")
  step_seconds+=("$seconds")
  printf -- '-- %s: %s\n' "$step_name" "$(mmss "$seconds")"
  step_name=""
}
step() {
  end_step
  step_name="$*"
  step_start=$SECONDS
  printf '\n== %s\n' "$*"
}
durations() {
  end_step
  printf '\n== step durations (wall clock)\n'
  local i
  for i in "${!step_names[@]}"; do
    printf '%9s  %s\n' "$(mmss "${step_seconds[$i]}")" "${step_names[$i]}"
  done
  printf '%9s  %s\n' "$(mmss "$SECONDS")" "total"
}
on_exit() {
  local status=$?
  if ((status != 0)); then
    [[ -z "$step_name" ]] || step_name+=" (FAILED)"
    durations
  fi
}
trap on_exit EXIT

step "format (clang-format --dry-run -Werror over the tracked C++)"
# The tree is formatted (.clang-format); any finding fails the run. To fix:
# cmake --build --preset release --target format
command -v clang-format >/dev/null 2>&1 || {
  echo "clang-format not found (scripts/setup.sh --tests installs it)" >&2
  exit 1
}
git ls-files -z '*.cpp' '*.h' | xargs -0 clang-format --dry-run -Werror
echo "$(git ls-files '*.cpp' '*.h' | wc -l) files formatted"

step "release build"
cmake --preset release >/dev/null
cmake --build --preset release -j "$jobs"
step "release tests"
ctest --preset release -j "$jobs" -LE web | tee build/release/ctest-summary.txt
step "browser viewer test (headless Chromium, the real server)"
npm run --silent build:web
ctest --preset release -L web | tee build/release/ctest-web-summary.txt

step "ASan+UBSan build (unit tests)"
cmake --preset asan >/dev/null
# unit_tests: every executable with a test labelled unit (tests/CMakeLists.txt).
cmake --build --preset asan -j "$jobs" --target unit_tests
step "ASan+UBSan tests"
ctest --preset asan -j "$jobs" -L unit | tee build/asan/ctest-summary.txt

step "ThreadSanitizer build (network and integration tests)"
cmake --preset tsan >/dev/null
# tsan_tests: the executables with tests labelled tsan, and the programs they start.
cmake --build --preset tsan -j "$jobs" --target tsan_tests
step "ThreadSanitizer tests"
# Label tsan: the network unit tests, the server's integration tests and the cluster tests
# (compute and edge nodes under TSan) but the stalled-edge one, which counts level-2 frames a
# second, more than a TSan-built compute node makes at 60 Hz (tests/integration/CMakeLists.txt).
ctest --preset tsan -j "$jobs" -L tsan | tee build/tsan/ctest-summary.txt

if command -v clang++ >/dev/null 2>&1; then
  step "fuzz build (clang, libFuzzer + ASan+UBSan)"
  cmake --preset fuzz >/dev/null
  # fuzzers: the fuzz targets and the libraries they link, not the programs (tests/fuzz).
  cmake --build --preset fuzz -j "$jobs" --target fuzzers
  fuzzers=()
  for fuzzer in build/fuzz/tests/fuzz/fuzz_*; do
    [[ -f "$fuzzer" && -x "$fuzzer" ]] && fuzzers+=("$fuzzer")
  done
  if ((${#fuzzers[@]} == 0)); then
    echo "no fuzz targets in build/fuzz/tests/fuzz" >&2
    exit 1
  fi
  if [[ -n "${FUZZ_SECONDS:-}" ]]; then
    fuzz_seconds=$FUZZ_SECONDS
  else
    fuzz_seconds=$((fuzz_total_seconds / ${#fuzzers[@]}))
    ((fuzz_seconds >= fuzz_min_seconds)) || fuzz_seconds=$fuzz_min_seconds
  fi
  step "fuzzers (${#fuzzers[@]} targets, ${fuzz_seconds}s each: $((fuzz_seconds * ${#fuzzers[@]}))s)"
  for fuzzer in "${fuzzers[@]}"; do
    name=$(basename "$fuzzer")
    corpus="build/fuzz/corpus/$name"
    mkdir -p "$corpus"
    seeds="tests/fuzz/seeds/${name#fuzz_}"
    args=("$corpus")
    [[ -d "$seeds" ]] && args+=("$seeds")
    [[ "$name" == fuzz_gltf ]] && args+=(node_modules/@webxr-input-profiles/assets/dist/profiles/generic-hand)
    [[ "$name" == fuzz_lz_string || "$name" == fuzz_leap_recording ]] && args+=(node_modules/leapjs-plugins/main/transform)
    echo "-- $name"
    regressions="tests/fuzz/regressions/${name#fuzz_}"
    if [[ -d "$regressions" ]]; then
      "$fuzzer" "$regressions"/* 2>&1 | tail -n 1  # inputs that once crashed: must pass now
    fi
    "$fuzzer" -max_total_time="$fuzz_seconds" -print_final_stats=0 -rss_limit_mb=2048 "${args[@]}" 2>&1 | tail -n 2
  done
else
  echo "clang++ not found: fuzzers skipped (scripts/setup.sh --tests installs it)" >&2
  exit 1
fi
count() { grep -oE 'tests failed out of [0-9]+' "$1" | grep -oE '[0-9]+$' | tail -n 1; }
total=$(( $(count build/release/ctest-summary.txt) + $(count build/release/ctest-web-summary.txt) + $(count build/asan/ctest-summary.txt) + $(count build/tsan/ctest-summary.txt) ))
end_step
if command -v ccache >/dev/null 2>&1; then
  printf '\n== ccache\n'
  echo "this run:"
  ccache --show-log-stats | grep -E '^ *(Hits|Misses):' || true
  ccache --show-stats | grep -E 'Cache size' || true
fi
durations
printf '\n== %s\n' "all tests passed"
echo "${total} passed, 0 failed"
