#!/usr/bin/env bash
# Quick start: install dependencies, build (release), and run `voxdag demo` on the built-in scene.
# Usage: scripts/demo.sh [extra voxdag demo options]
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/bootstrap.sh
cmake --preset release >/dev/null
cmake --build --preset release --target voxdag_cli -j "$(nproc)"
mkdir -p out
./build/release/bin/voxdag demo -o out/demo.vdag "$@"
