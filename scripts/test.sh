#!/usr/bin/env bash
# Installs dependencies, builds and runs the whole test suite.
# Usage: scripts/test.sh              optimized build (preset release)
#        scripts/test.sh --sanitize   AddressSanitizer + UndefinedBehaviorSanitizer build (preset asan)
# CI (.ci/run) runs both.
set -euo pipefail
cd "$(dirname "$0")/.."
preset=release
if [[ "${1:-}" == "--sanitize" ]]; then
  preset=asan
  # assimp leaks a file handle object when its glTF reader fails on a broken buffer (not ours).
  export LSAN_OPTIONS="suppressions=$PWD/tests/lsan.supp:print_suppressions=0"
  export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
fi
scripts/bootstrap.sh
cmake --preset "$preset" >/dev/null
cmake --build --preset "$preset" -j "$(nproc)"
ctest --preset "$preset" -j "$(nproc)"
