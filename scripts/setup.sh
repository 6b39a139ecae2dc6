#!/usr/bin/env bash
# Installs the build and run dependencies from Debian 12's archive, then configures and
# builds the project. Idempotent: packages already present are skipped by apt-get and an
# existing build directory is reused.
#
# Usage: scripts/setup.sh [--run | --test] [BUILD_DIR]
#   --run   what the main job needs (scripts/run.sh): the packages the stages build with and
#           only the executables safescad-up starts, so a newcomer sees a journey in minutes;
#   --test  (default) everything: test, fuzz and benchmark packages and every target.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
mode=test
case "${1:-}" in
  --run) mode=run; shift ;;
  --test) mode=test; shift ;;
  -*) echo "setup: unknown option $1 (use --run or --test)" >&2; exit 2 ;;
esac
build=${1:-"$here/build"}

# Everything a stage executable builds with (CMake configures only with all of these).
packages=(
  build-essential cmake pkg-config git
  cyclonedds-dev cyclonedds-tools          # DDS middleware (C API), idlc, ddsperf
  libeigen3-dev                            # linear algebra (synthesis, analyser)
  libspdlog-dev libfmt-dev                 # logging
  nlohmann-json3-dev                       # JSON files (tables, summaries)
  libcli11-dev                             # command lines
  libtomlplusplus-dev                      # configuration files
  libssl-dev                               # table digests and signatures
  libtinyxml2-dev                          # start-up check of the Cyclone DDS configuration
  libgtest-dev libgmock-dev libbenchmark-dev  # CMake finds them at configure time
  libboost-math-dev                        # Gamma quantiles of the driver-rate estimator (adapt/)
  libcpp-httplib-dev                       # HTTP server of safescad-dashboard (dashboard/; 0.7 MB)
)
# Only the tests, fuzzers, benchmarks and the camera source (safescad-monitor --source camera)
# need these; the main job builds and runs without them.
test_packages=(
  openssl                                  # security test certificates
  clang libclang-rt-14-dev                 # fuzz targets: libFuzzer, AddressSanitizer, UBSan (fuzz/)
  iproute2 procps                          # tests: ip, ps, pkill
  clang-format                             # the format check (scripts/check-format.sh, CTest format)
  chromium chromium-driver                 # browser tests of the dashboard (tests/browser; ~380 MB installed)
  # camera source (monitor/): capture, Haar face search, solvePnP; the cascades; dlib's
  # 68-point landmarks (libdlib-data: shape_predictor_68_face_landmarks.dat, 99.7 MB).
  # imgcodecs and photo only for the test scenes (photo loading, eyelid inpainting).
  libopencv-core-dev libopencv-imgproc-dev libopencv-objdetect-dev libopencv-videoio-dev libopencv-calib3d-dev
  libopencv-imgcodecs-dev libopencv-photo-dev opencv-data
  libdlib-dev libdlib-data
)
# The executables the main job runs: safescad-up and the four stages. SAFESCAD_RUN_EXTRA
# names more (scripts/run.sh adds safescad-adapt for --adapt, safescad-dashboard for
# --dashboard), so a plain journey does not wait for them to build.
run_targets=(safescad-up safescad-monitor safescad-analyse safescad-plan safescad-execute ${SAFESCAD_RUN_EXTRA:-})

[ "$mode" = test ] && packages+=("${test_packages[@]}")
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
if [ "$mode" = test ] && { [ ! -f "$faces/astronaut.png" ] || [ ! -f "$faces/grace_hopper.jpg" ]; }; then
  tmp=$(mktemp -d)
  (cd "$tmp" && apt-get download python3-skimage python-matplotlib-data >/dev/null &&
    for d in ./*.deb; do dpkg-deb -x "$d" x; done)
  mkdir -p "$faces"
  cp "$tmp/x/usr/lib/python3/dist-packages/skimage/data/astronaut.png" "$faces/"
  cp "$tmp/x/usr/share/matplotlib/mpl-data/sample_data/grace_hopper.jpg" "$faces/"
  rm -rf "$tmp"
fi

cmake -S "$here" -B "$build" -DCMAKE_BUILD_TYPE=${CMAKE_BUILD_TYPE:-RelWithDebInfo} ${SAFESCAD_CMAKE_ARGS:-}
if [ "$mode" = run ]; then
  cmake --build "$build" -j "$(nproc)" --target "${run_targets[@]}"
else
  cmake --build "$build" -j "$(nproc)"
fi
