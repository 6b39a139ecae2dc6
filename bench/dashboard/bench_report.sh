#!/usr/bin/env bash
# Measures what safescad-up --report costs a journey at a high time scale (docs/dashboard.md):
# RUNS alternating pairs of the same journey (same seed) without and with --report; per run
# the wall time of safescad-up, the journey time the monitor simulated, the loop's deadline
# misses and lost samples over every topic and reader, the analyser's stale unknowns (samples
# that came too late: the loop falling behind its clock), the stages' CPU, and with --report
# the recording dashboard's CPU, the page's size and the time safescad-up took to write it.
# usage: bench/dashboard/bench_report.sh BUILD_DIR [RUNS=3] [JOURNEY_S=3600] [TIME_SCALE=200] [RATE_HZ=10] [SEED=7]
set -euo pipefail
build=${1:?build dir}
runs=${2:-3}
journey=${3:-3600}
scale=${4:-200}
rate=${5:-10}
seed=${6:-7}
bin=$build/bin
dir=$(mktemp -d /tmp/bench-report-XXXXXX)
echo "uptime: $(uptime)"
echo "journey ${journey} s at ${scale}x, ${rate} Hz, analyser rules, seed ${seed}; ${runs} alternating pairs"
printf '%-8s %4s %8s %9s %9s %6s %6s %10s %9s %9s %9s\n' mode run wall_s simulated deadline lost stale stages_cpu dash_cpu report_kB write_ms
for i in $(seq "$runs"); do
  for mode in plain report; do
    d="$dir/$mode-$i"
    mkdir -p "$d"
    extra=()
    [ "$mode" = report ] && extra=(--report "$d/journey.html")
    domain=$((150 + RANDOM % 60))
    t0=$(date +%s.%N)
    "$bin/safescad-up" --journey "$journey" --time-scale "$scale" --rate "$rate" --analyser rules --seed "$seed" \
      --domain "$domain" --summary "$d/summary.json" --log-dir "$d/up" "${extra[@]}" > "$d/up.out" 2>&1
    t1=$(date +%s.%N)
    python3 - "$d" "$mode" "$i" "$t0" "$t1" <<'PY'
import json, os, re, sys
d, mode, i, t0, t1 = sys.argv[1:]
s = json.load(open(f"{d}/summary.json"))
deadline = lost = 0
for t in s["topics"].values():
    for c in t.get("by_stage", {}).values():
        deadline += c.get("deadline_missed", 0)
        lost += c.get("lost", 0)
stale = json.load(open(f"{d}/up/analyse.stats.json")).get("stale_unknowns", -1)
cpu = sum(v["cpu_s"] for k, v in s["stages"].items() if k != "dashboard")
dash = s["stages"].get("dashboard", {}).get("cpu_s", float("nan"))
kb = ms = float("nan")
if mode == "report":
    kb = os.path.getsize(f"{d}/journey.html") / 1024
    m = re.search(r"report written to .* \(([0-9]+) kB in ([0-9]+) ms\)", open(f"{d}/up.out").read())
    if m: ms = float(m.group(2))
print(f"{mode:<8} {i:>4} {float(t1) - float(t0):8.2f} {s['journey_simulated_s']:9.0f} {deadline:9d} {lost:6d} "
      f"{stale:6d} {cpu:10.2f} {dash:9.2f} {kb:9.0f} {ms:9.0f}")
PY
  done
done
echo "files in $dir"
