#!/usr/bin/env bash
# Installs every build and run dependency from Debian 12's archive, then configures and
# builds the project. Idempotent: packages already present are skipped by apt-get and an
# existing build directory is reused. Usage: scripts/setup.sh [BUILD_DIR]
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
build=${1:-"$here/build"}

packages=(
  build-essential cmake pkg-config git
  cyclonedds-dev cyclonedds-tools          # DDS middleware (C API), idlc, ddsperf
  libeigen3-dev                            # linear algebra (synthesis, analyser)
  libspdlog-dev libfmt-dev                 # logging
  nlohmann-json3-dev                       # JSON files (tables, summaries)
  libcli11-dev                             # command lines
  libtomlplusplus-dev                      # configuration files
  libssl-dev openssl                       # table digests and signatures; security test certificates
  libtinyxml2-dev                          # start-up check of the Cyclone DDS configuration
  libgtest-dev libgmock-dev libbenchmark-dev
  libboost-math-dev                        # Gamma quantiles of the driver-rate estimator (adapt/)
  clang libclang-rt-14-dev                 # fuzz targets: libFuzzer, AddressSanitizer, UBSan (fuzz/)
  iproute2 procps                          # tests: ip, ps, pkill
  libcpp-httplib-dev                       # HTTP server of safescad-dashboard (dashboard/; 0.7 MB)
  chromium chromium-driver                 # browser tests of the dashboard (tests/browser; ~380 MB installed)
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  echo "setup: installing ${missing[*]}"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

cmake -S "$here" -B "$build" -DCMAKE_BUILD_TYPE=${CMAKE_BUILD_TYPE:-RelWithDebInfo} ${SAFESCAD_CMAKE_ARGS:-}
cmake --build "$build" -j "$(nproc)"
