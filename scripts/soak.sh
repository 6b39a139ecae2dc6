#!/usr/bin/env bash
# The day-long soak (issue 15, docs/failsafe.md "Soak"): builds the four stages and adapt
# with AddressSanitizer + UBSan in their own build directory and runs tests/soak's journey,
# 24 simulated hours at 100x by default (about 15 minutes of wall time plus the build).
# Fails on any sanitizer report (LeakSanitizer included, at each process's exit), lost reliable
# sample, unanswered plan, or inconsistent state and counters; in a build without sanitizers
# (--no-sanitize) also on memory growth above 1 MiB per stage after the first hour (under ASan
# RSS is its quarantine and shadow memory: the table is printed, the bound is not checked).
# Keep the machine otherwise idle: at 100x a stage starved of CPU for a second misses its
# deadlines like a hung one (the first ASan day, run beside a 2-thread validation, lost the
# planner for a second).
#
#   scripts/soak.sh [--hours H] [--time-scale S] [--seed N] [--no-sanitize] [--build-dir DIR]
#
# Packages and build through scripts/setup.sh (the main job's packages; only the stages,
# adapt and the soak are built). CI runs the short version instead (ctest soak_short, label
# soak-short, in the normal build).
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
hours=24 scale=100 seed=7 sanitize=address build=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    --hours) hours=${2:?--hours needs a value}; shift 2 ;;
    --time-scale) scale=${2:?--time-scale needs a value}; shift 2 ;;
    --seed) seed=${2:?--seed needs a value}; shift 2 ;;
    --no-sanitize) sanitize=""; shift ;;
    --build-dir) build=${2:?--build-dir needs a directory}; shift 2 ;;
    -h|--help) sed -n '2,17p' "$0"; exit 0 ;;
    *) echo "soak.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
for v in "$hours" "$scale" "$seed"; do
  [[ "$v" =~ ^[0-9]+([.][0-9]+)?$ ]] || { echo "soak.sh: '$v' is not a positive number" >&2; exit 2; }
done
build=${build:-"$here/build-soak${sanitize:+-$sanitize}"}
# The main job's packages suffice; build only the soak and the processes it starts.
SAFESCAD_CMAKE_ARGS="-DSAFESCAD_SANITIZE=${sanitize:-OFF}" SAFESCAD_RUN_EXTRA="safescad-adapt test_soak" \
  "$here/scripts/setup.sh" --run "$build"
export ASAN_OPTIONS=${ASAN_OPTIONS:-halt_on_error=1:detect_leaks=1:abort_on_error=0}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1}
export SAFESCAD_REQUIRE_DDS_CONFIG=1  # as scripts/test.sh: no stage falls back to Cyclone's defaults
echo "soak: $hours simulated hours at ${scale}x, seed $seed, sanitize=${sanitize:-off}, build $build"
SAFESCAD_SOAK_HOURS=$hours SAFESCAD_SOAK_TIME_SCALE=$scale SAFESCAD_SOAK_SEED=$seed \
  "$build/bin/test_soak" --gtest_color=no
