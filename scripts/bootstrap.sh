#!/usr/bin/env bash
# Installs every Debian package voxdag needs to build, test and benchmark.
# Usage: scripts/bootstrap.sh [--with-fuzz]   (run as root, or with sudo available)
# Idempotent: packages already present are skipped by apt-get.
set -euo pipefail

packages=(
  build-essential cmake ninja-build pkg-config git
  libfmt-dev libspdlog-dev libcli11-dev nlohmann-json3-dev libexpected-dev
  libxxhash-dev libzstd-dev libtbb-dev robin-map-dev libglm-dev
  libpng-dev libstb-dev libturbojpeg0-dev libwebp-dev libavif-dev libjxl-dev
  libassimp-dev libtinygltf-dev libmeshoptimizer-dev
  libgtest-dev libgmock-dev librapidcheck-dev libbenchmark-dev
  libembree-dev
  pybind11-dev python3-dev python3-numpy python3-pytest python3-matplotlib
  libcpp-httplib-dev
  libopenmpi-dev openmpi-bin
  chromium nodejs python3
)
# libopenmpi-dev, openmpi-bin: the optional MPI engine (build --mpi, CMake VOXDAG_MPI) and its
# tests (mpirun). libcpp-httplib-dev: the `voxdag view` server. chromium (headless, SwiftShader WebGL2), nodejs
# (the DevTools-protocol driver tests/web/cdp_shot.mjs, no npm packages) and python3 (a plain
# static server for export-web) only run the browser tests, which skip without them.
if [[ "${1:-}" == "--with-fuzz" ]]; then
  packages+=(clang-19 libclang-rt-19-dev)
fi

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]} == 0)); then
  echo "bootstrap: all ${#packages[@]} packages already installed"
  exit 0
fi

SUDO=""
if [[ $(id -u) -ne 0 ]]; then SUDO="sudo"; fi
echo "bootstrap: installing ${missing[*]}"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
