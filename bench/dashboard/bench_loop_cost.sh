#!/usr/bin/env bash
# Cost of a dashboard to the loop (docs/dashboard.md "Cost to the loop"): alternating
# safescad-bench-loop runs on one DDS domain, without and with safescad-dashboard observing that
# domain and PAGES open event streams (what an open page holds). Prints one row per run and
# writes each run's JSON next to it.
# DASH_ARGS adds options to the dashboard, e.g. DASH_ARGS="--nice 0" for the normal priority.
# usage: bench/dashboard/bench_loop_cost.sh BUILD_DIR [PAIRS=3] [SECONDS=30] [RATE_HZ=100] [PAGES=2]
set -euo pipefail
build=${1:?build dir}
pairs=${2:-3}
secs=${3:-30}
rate=${4:-100}
pages=${5:-2}
bin=$build/bin
dir=$(mktemp -d /tmp/bench-loop-cost-XXXXXX)
domain=$((150 + RANDOM % 60))
port=$((20000 + RANDOM % 20000))
run() { # $1 = without|with, $2 = run number
  local dash=""
  local pids=()
  if [ "$1" = with ]; then
    "$bin/safescad-dashboard" --domain "$domain" --port "$port" --log-level warn ${DASH_ARGS:-} &
    dash=$!
    for _ in $(seq 100); do curl -s -o /dev/null "http://127.0.0.1:$port/healthz" && break; sleep 0.1; done
    for _ in $(seq "$pages"); do
      curl -sN "http://127.0.0.1:$port/api/events" > /dev/null &
      pids+=($!)
    done
  fi
  "$bin/safescad-bench-loop" --rates "$rate" --duration "$secs" --domain "$domain" \
    --json "$dir/$1-$2.json" > "$dir/$1-$2.txt" 2>&1
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  if [ -n "$dash" ]; then kill -INT "$dash"; wait "$dash" || true; fi
  python3 - "$dir/$1-$2.json" "$1" "$2" "$(cut -d' ' -f1 /proc/loadavg)" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))[0]
print(f"| {sys.argv[2]}, run {sys.argv[3]} | {r['e2e_median_us']:.0f} | {r['e2e_p99_us']:.0f} | "
      f"{r['e2e_max_us']:.0f} | {r['ddsperf_rtt_median_us']:.0f}/{r['ddsperf_rtt_p99_us']:.0f} | "
      f"{r['reliable_lost']} | {sys.argv[4]} |")
PY
}
echo "| | median (us) | p99 (us) | max (us) | ddsperf rtt median/p99 (us) | reliable lost | load |"
echo "|---|---|---|---|---|---|---|"
for i in $(seq "$pairs"); do
  run without "$i"
  run with "$i"
done
echo "runs in $dir"
