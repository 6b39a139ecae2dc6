#!/usr/bin/env bash
# Builds the project with a sanitizer and runs tests under it (docs/sanitizers.md).
#
#   scripts/sanitize.sh address [--label L ...] [--regex R] [--target T ...] [--jobs N]
#   scripts/sanitize.sh thread  [--label L ...] [--regex R] [--target T ...] [--jobs N]
#
# address: AddressSanitizer + LeakSanitizer + UBSan (UBSan aborts on its first report);
#          default labels: unit closedloop.
# thread:  ThreadSanitizer; default: the unit tests of the multi-threaded parts (synth's
#          search and its pool, adapt's background re-synthesis, validate's workers, the
#          stage runtime, TakeCounted and the stage logic of every stage).
# The build directory is $SAFESCAD_BUILD_DIR, or build-asan / build-tsan in the repository
# (CMAKE_BUILD_TYPE, default RelWithDebInfo). Only the targets the chosen labels need are
# built when every label is unit or closedloop; any other label builds everything;
# --target builds only the named targets (pick their tests with --regex: executables built
# earlier would run as they are).
# Every sanitizer report goes to a file under <build>/sanitizer-logs/<run> (child processes
# of the multi-process tests too, whose exit status a test may not look at); the script
# exits non-zero on any failed test or any report.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)

usage() {
  sed -n '2,11p' "$0" | sed 's/^# \{0,1\}//' >&2
  exit 2
}
[[ $# -ge 1 ]] || usage
mode=$1
shift
case "$mode" in
address) dir=build-asan ;;
thread) dir=build-tsan ;;
*)
  echo "sanitize.sh: unknown sanitizer '$mode' (expected address or thread)" >&2
  usage
  ;;
esac
labels=()
targets=()
regex=""
jobs=$(nproc)
while [[ $# -gt 0 ]]; do
  case "$1" in
  --label)
    [[ $# -ge 2 ]] || { echo "sanitize.sh: --label needs a value" >&2; exit 2; }
    labels+=("$2")
    shift 2
    ;;
  --regex)
    [[ $# -ge 2 ]] || { echo "sanitize.sh: --regex needs a value" >&2; exit 2; }
    regex=$2
    shift 2
    ;;
  --target)
    [[ $# -ge 2 ]] || { echo "sanitize.sh: --target needs a value" >&2; exit 2; }
    targets+=("$2")
    shift 2
    ;;
  --jobs)
    [[ $# -ge 2 && $2 =~ ^[1-9][0-9]*$ ]] || { echo "sanitize.sh: --jobs needs a positive number" >&2; exit 2; }
    jobs=$2
    shift 2
    ;;
  -h | --help) usage ;;
  *)
    echo "sanitize.sh: unknown argument '$1'" >&2
    usage
    ;;
  esac
done

build=${SAFESCAD_BUILD_DIR:-"$here/$dir"}
supp="$here/scripts/sanitizers"

# The unit-test executables (tests/unit/<component>/CMakeLists.txt), and those of the
# multi-threaded parts for TSan.
mapfile -t unit_targets < <(grep -ho 'safescad_add_unit_test([a-z0-9_]*' "$here"/tests/unit/*/CMakeLists.txt |
  sed 's/.*(//')
tsan_targets=(synth_search_test synth_evaluate_test synth_perception_test adapt_adaptation_test adapt_process_test adapt_estimator_test
  test_validate test_common test_plan test_execute analyse_unit_tests monitor_unit_tests)
if [[ ${#labels[@]} -eq 0 ]]; then
  if [[ $mode == address ]]; then labels=(unit closedloop); else labels=(unit); fi
  [[ $mode == thread && ${#targets[@]} -eq 0 ]] && targets=("${tsan_targets[@]}")
fi
if [[ ${#targets[@]} -eq 0 ]]; then
  targets=("${unit_targets[@]}")
  for l in "${labels[@]}"; do
    [[ $l == unit || $l == closedloop ]] || targets=(all)
  done
fi

echo "sanitize.sh: $mode in $build; labels: ${labels[*]}${regex:+; tests matching $regex}" >&2
t0=$(date +%s)
cmake -S "$here" -B "$build" -DCMAKE_BUILD_TYPE="${CMAKE_BUILD_TYPE:-RelWithDebInfo}" -DSAFESCAD_SANITIZE="$mode" >/dev/null
cmake --build "$build" -j "$jobs" --target "${targets[@]}"
t1=$(date +%s)
echo "sanitize.sh: build took $((t1 - t0)) s" >&2

logs="$build/sanitizer-logs/$(date +%Y%m%d-%H%M%S)"
mkdir -p "$logs"
# halt_on_error: the first report ends the process (a non-zero exit fails its test);
# log_path: every process writes its report where this script finds it afterwards.
export ASAN_OPTIONS="halt_on_error=1:abort_on_error=0:detect_leaks=1:check_initialization_order=1:strict_init_order=1:detect_stack_use_after_return=1:log_path=$logs/asan"
export LSAN_OPTIONS="suppressions=$supp/lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1:log_path=$logs/ubsan"
export TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:history_size=4:suppressions=$supp/tsan.supp:print_suppressions=0:log_path=$logs/tsan"

status=0
cd "$build"
export SAFESCAD_REQUIRE_DDS_CONFIG=1  # as scripts/test.sh: no test falls back to Cyclone's defaults
for l in "${labels[@]}"; do
  args=(-L "^$l\$" --output-on-failure --timeout 1800 --no-tests=error)
  [[ -n $regex ]] && args+=(-R "$regex")
  # Unit and closed-loop tests run in parallel as in scripts/test.sh; the multi-process
  # suites measure timing on real processes and run one at a time.
  [[ $l == unit || $l == closedloop ]] && args+=(-j "$jobs")
  ctest "${args[@]}" || status=1
  # UBSan in the ASan build prints its report to stderr whatever log_path says (measured
  # here); CTest's log of this label's run has it for the test processes themselves.
  pat='runtime error:|ERROR: (Address|Leak)Sanitizer|WARNING: ThreadSanitizer'
  if grep -q -E "$pat" Testing/Temporary/LastTest.log 2>/dev/null; then
    echo "sanitize.sh: sanitizer report(s) in CTest's log of label $l:" >&2
    grep -h -E -A3 "$pat" Testing/Temporary/LastTest.log | head -40 >&2
    status=1
  fi
done
t2=$(date +%s)
echo "sanitize.sh: tests took $((t2 - t1)) s" >&2

reports=$(find "$logs" -type f | sort)
if [[ -n $reports ]]; then
  echo "sanitize.sh: sanitizer reports:" >&2
  for f in $reports; do
    echo "==== $f" >&2
    cat "$f" >&2
  done
  status=1
else
  rmdir "$logs"
fi
[[ $status -eq 0 ]] && echo "sanitize.sh: $mode: clean" >&2 || echo "sanitize.sh: $mode: FAILED" >&2
exit $status
