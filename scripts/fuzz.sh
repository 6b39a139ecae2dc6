#!/usr/bin/env bash
# Long fuzzing runs of the parsers of outside input (fuzz/). The CTest tests (label fuzz)
# run each target for a few seconds; this script runs them for as long as you like, keeps
# what they find in build/fuzz/work/<target> (new inputs) and build/fuzz/artifacts
# (crashes, hangs, leaks), and stops at the first finding.
# Usage: scripts/fuzz.sh [SECONDS_PER_TARGET (default 300)] [TARGET...]
# Environment: SAFESCAD_BUILD_DIR (default build), FUZZ_JOBS (parallel jobs per target, default 1).
# A finding: add the artifact to fuzz/corpus/<target>/regression-<what>.<ext>, fix the
# parser, check `ctest -L fuzz` passes, and commit both.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
build=${SAFESCAD_BUILD_DIR:-"$here/build"}
seconds=${1:-300}
shift || true
fz="$build/fuzz/clang"
if [ ! -d "$fz" ]; then
  echo "fuzz: $fz missing: build the project with clang and libclang-rt-14-dev installed (scripts/setup.sh)" >&2
  exit 2
fi
cmake --build "$build" --target safescad_fuzzers
targets=("$@")
if ((${#targets[@]} == 0)); then
  for f in "$here"/fuzz/targets/*.cpp; do targets+=("$(basename "$f" .cpp)"); done
fi
mkdir -p "$build/fuzz/artifacts"
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
for t in "${targets[@]}"; do
  work="$build/fuzz/work/$t"
  mkdir -p "$work"
  echo "fuzz: $t for $seconds s (corpus $work + fuzz/corpus/$t)"
  jobs=()
  [ "${FUZZ_JOBS:-1}" -gt 1 ] && jobs=(-jobs="$FUZZ_JOBS" -workers="$FUZZ_JOBS")
  "$fz/fuzz_$t" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 "${jobs[@]}" \
    -artifact_prefix="$build/fuzz/artifacts/$t-" "$work" "$here/fuzz/corpus/$t"
done
echo "fuzz: no finding"
