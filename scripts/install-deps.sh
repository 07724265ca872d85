#!/usr/bin/env bash
# Installs every Debian 12 package semfuse needs to build, test and run its demo.
# Idempotent: packages already present are not touched, and apt is not called at all
# when nothing is missing. Needs root (or sudo) and Debian's package archive.
set -euo pipefail

packages=(
  build-essential cmake pkg-config git
  ninja-build             # the sanitizer and fuzz builds (make test-asan, test-tsan, fuzz-smoke)
  libeigen3-dev           # geometry, linear algebra
  libopencv-dev           # images (imgcodecs, imgproc), DNN (the image networks)
  libyaml-cpp-dev         # configs, label spaces, sequence manifests
  nlohmann-json3-dev      # metrics.json, Ouster metadata
  libcli11-dev            # the semfuse command line
  libgtest-dev libgmock-dev
  libbenchmark-dev
  libpcap-dev             # Ouster UDP packet captures
  libembree-dev libtbb-dev  # simulator ray casting
  robin-map-dev           # voxel hash map
  liboctomap-dev          # bench_mapping: the OctoMap comparison
  zlib1g-dev              # deflate for .npz sequence files
  libdeflate-dev          # CRC-32 of MCAP chunks (PCLMUL)
  libzstd-dev liblz4-dev  # MCAP chunk compression
  libbz2-dev              # bz2 chunks of ROS 1 bags
  python3-rosbag python3-roslz4 python3-sensor-msgs python3-nav-msgs python3-tf2-msgs python3-geometry-msgs
                          # tests: ROS 1 bags written by Debian's rosbag
  libtorch-dev            # the LiDAR network (SalsaNext), CPU
  libopenblas0            # BLAS for LibTorch: the reference BLAS is about 4x slower
  clang-16 libfuzzer-16-dev libclang-rt-16-dev  # the fuzz targets (make fuzz-smoke)
  pybind11-dev python3-dev python3-numpy python3-pytest  # the Python module and its tests
  chromium                # the viewer's browser test (headless, driven by playwright-core)
)

# node and npm run the MCAP checks by independent tools (tests/mcap_node); Debian's
# packages only where the machine has none.
if ! command -v node >/dev/null || ! command -v npm >/dev/null; then
  packages+=(nodejs npm)
fi

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages present"
  exit 0
fi

echo "install-deps: installing ${missing[*]}"
sudo_cmd=()
[ "$(id -u)" -ne 0 ] && sudo_cmd=(sudo)
apt_opts=(-o DPkg::Lock::Timeout=600 -y --no-install-recommends)
export DEBIAN_FRONTEND=noninteractive
"${sudo_cmd[@]}" apt-get -o DPkg::Lock::Timeout=600 update -q
"${sudo_cmd[@]}" apt-get "${apt_opts[@]}" install "${missing[@]}"
