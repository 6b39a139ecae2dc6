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
  # camera source (monitor/): capture, Haar face search, solvePnP; the cascades; dlib's
  # 68-point landmarks (libdlib-data: shape_predictor_68_face_landmarks.dat, 99.7 MB).
  # imgcodecs and photo only for the test scenes (photo loading, eyelid inpainting).
  libopencv-core-dev libopencv-imgproc-dev libopencv-objdetect-dev libopencv-videoio-dev libopencv-calib3d-dev
  libopencv-imgcodecs-dev libopencv-photo-dev opencv-data
  libdlib-dev libdlib-data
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

 # Real face photographs for the camera tests (docs/monitor.md: licences), taken from two
# Debian packages without installing them (or their Python stacks).
faces="$build/testdata/faces"
if [ ! -f "$faces/astronaut.png" ] || [ ! -f "$faces/grace_hopper.jpg" ]; then
  tmp=$(mktemp -d)
  (cd "$tmp" && apt-get download python3-skimage python-matplotlib-data >/dev/null &&
    for d in ./*.deb; do dpkg-deb -x "$d" x; done)
  mkdir -p "$faces"
  cp "$tmp/x/usr/lib/python3/dist-packages/skimage/data/astronaut.png" "$faces/"
  cp "$tmp/x/usr/share/matplotlib/mpl-data/sample_data/grace_hopper.jpg" "$faces/"
  rm -rf "$tmp"
fi

cmake -S "$here" -B "$build" -DCMAKE_BUILD_TYPE=${CMAKE_BUILD_TYPE:-RelWithDebInfo} ${SAFESCAD_CMAKE_ARGS:-}
cmake --build "$build" -j "$(nproc)"
