#!/usr/bin/env bash
# Measures safescad-dashboard beside a real loop in real time (docs/dashboard.md):
#  - its CPU (share of one core) with N open event streams (what an open page holds) at a
#    given sensor rate, from safescad-up's per-stage CPU accounting;
#  - the update latency from a sample's publication (its wall stamp) to its arrival at a
#    stream reader, for every update one stream receives (newest and oldest sample in it).
# usage: bench/dashboard/bench_dashboard.sh BUILD_DIR [PAGES=10] [SECONDS=60] [RATE_HZ=100] [UPDATE_MS=100]
set -euo pipefail
build=${1:?build dir}
pages=${2:-10}
secs=${3:-60}
rate=${4:-100}
bin=$build/bin
dir=$(mktemp -d /tmp/bench-dashboard-XXXXXX)
domain=$((150 + RANDOM % 60))
port=$((20000 + RANDOM % 20000))
"$bin/safescad-up" --dashboard "$port" --rate "$rate" --time-scale 1 --journey "$secs" --domain "$domain" \
  --startup 2 --summary "$dir/summary.json" --log-dir "$dir/up" --quiet &
up=$!
for _ in $(seq 100); do curl -s -o /dev/null "http://127.0.0.1:$port/healthz" && break; sleep 0.1; done
pids=()
for i in $(seq 2 "$pages"); do
  curl -sN --max-time "$((secs + 3))" "http://127.0.0.1:$port/api/events" > /dev/null &
  pids+=($!)
done
# One stream timed by a reader that stamps each update on arrival: now - wall stamp of the
# newest and of the oldest sample the update carries (the worst case of that update).
if [ "$pages" -ge 1 ]; then
  timeout "$((secs + 5))" python3 -u -c '
import json, sys, time, urllib.request
out = open(sys.argv[2], "w")
with urllib.request.urlopen(sys.argv[1]) as r:
    event = None
    for raw in r:
        line = raw.decode().rstrip("\n")
        if line.startswith("event: "):
            event = line[7:]
        elif line.startswith("data: ") and event == "delta":
            now = time.time_ns()
            for v in json.loads(line[6:])["vehicles"].values():
                if v.get("wall_ns") and v.get("oldest_wall_ns"):
                    out.write("%.3f %.3f\n" % ((now - v["wall_ns"]) / 1e6, (now - v["oldest_wall_ns"]) / 1e6))
            out.flush()
' "http://127.0.0.1:$port/api/events" "$dir/latency_ms.txt" || true &
  pids+=($!)
fi
wait "$up"
# The readers end themselves (--max-time) shortly after the journey.
for p in "${pids[@]}"; do wait "$p" || true; done
python3 - "$dir" "$pages" "$secs" "$rate" <<'PY'
import json, sys
d, pages, secs, rate = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4])
s = json.load(open(d + "/summary.json"))
st = s["stages"]
cpu = {k: v["cpu_s"] for k, v in st.items()}
print(f"{pages} streams, {rate:g} Hz, {secs:g} s: dashboard CPU {100*cpu.get('dashboard',0)/secs:.2f} % of one core; "
      + ", ".join(f"{k} {100*v/secs:.2f} %" for k, v in sorted(cpu.items()) if k != "dashboard"))
try:
    rows = [tuple(map(float, x.split())) for x in open(d + "/latency_ms.txt") if x.strip()]
except FileNotFoundError:
    rows = []
for name, col in (("newest", 0), ("oldest", 1)):
    lat = sorted(r[col] for r in rows)
    if lat:
        q = lambda p: lat[min(len(lat) - 1, int(p * len(lat)))]
        print(f"update latency, {name} sample of each update -> stream reader over {len(lat)} updates: "
              f"median {q(.5):.0f} ms, p95 {q(.95):.0f} ms, max {lat[-1]:.0f} ms")
PY
rm -rf "$dir"
