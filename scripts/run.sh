#!/usr/bin/env bash
# Sets up (Debian packages + build) and runs the main job: one simulated 4-hour journey
# of the whole loop on loopback DDS with the embedded default instance and controller,
# accelerated 100x (about 2.5 minutes). Extra arguments go to safescad-up, e.g.
#   scripts/run.sh --journey 600 --time-scale 50 --analyser rules --summary out.json
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
build=${SAFESCAD_BUILD_DIR:-"$here/build"}
# Only what this journey starts is built: the stages, and adapt / the dashboard (for --dashboard
# and --report) when asked for.
extra=""
for a in "$@"; do
  case "$a" in
    --adapt) extra+=" safescad-adapt" ;;
    --dashboard|--dashboard=*|--report|--report=*) extra+=" safescad-dashboard" ;;  # --report records through it
  esac
done
SAFESCAD_RUN_EXTRA="$extra" "$here/scripts/setup.sh" --run "$build"
controller=()
[ -f "$here/deploy/controllers/default.json" ] && controller=(--controller "$here/deploy/controllers/default.json")
exec "$build/bin/safescad-up" --journey 14400 --time-scale 100 "${controller[@]}" \
  --summary "$build/journey-summary.json" "$@"
