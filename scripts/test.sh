#!/usr/bin/env bash
# Sets up (Debian packages + build) and runs every test: unit tests in parallel, the
# in-process closed-loop tests in parallel, then the multi-process tests (integration,
# fault, multihost, security, assurance, packaging, soak-short ...) one at a time, since they measure
# timing on real processes. Exit code non-zero on any failure.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
build=${SAFESCAD_BUILD_DIR:-"$here/build"}
"$here/scripts/setup.sh" --test "$build"
cd "$build"
# No test may fall back to Cyclone's defaults (multicast on the default interface): a DDS
# participant of any test process is refused unless CYCLONEDDS_URI names a configuration.
export SAFESCAD_REQUIRE_DDS_CONFIG=1
status=0
ctest -L unit -j "$(nproc)" --output-on-failure --timeout 300 || status=1
ctest -L closedloop -j "$(nproc)" --output-on-failure --timeout 300 || status=1
# The day-long soak (label soak) is not part of it: scripts/soak.sh runs it. Its short
# version (label soak-short) is.
ctest -LE '^(unit|closedloop|soak)$' --output-on-failure --timeout 600 || status=1
exit $status
