#!/usr/bin/env bash
# Runs every rapidcheck property test (RC_GTEST_PROP in tests/) on N random seeds, for people
# hunting bugs; CI runs them on one fixed seed (scripts/test.sh). Prints each failing seed and
# the RC_PARAMS line that reproduces it; exits 1 if any seed failed.
# Usage: scripts/property_seeds.sh N [--preset release] [--max-success K]
#   N              number of seeds (each a fresh random 64-bit seed)
#   --preset P     the CMake preset whose build to test (default release; it must be built)
#   --max-success  cases per property and seed (rapidcheck's max_success, default 100)
set -euo pipefail
cd "$(dirname "$0")/.."
n="${1:?usage: scripts/property_seeds.sh N [--preset P] [--max-success K]}"
shift
preset=release
max_success=100
while [[ $# -gt 0 ]]; do
  case "$1" in
    --preset) preset="$2"; shift 2 ;;
    --max-success) max_success="$2"; shift 2 ;;
    *) echo "property_seeds.sh: unknown option '$1'" >&2; exit 2 ;;
  esac
done
# ctest names a gtest case "Suite.Name"; RC_GTEST_PROP(Suite, Name, ...) declares one.
regex="^($(grep -rhoE 'RC_GTEST_PROP\(\s*\w+,\s*\w+' tests | sed -E 's/RC_GTEST_PROP\(\s*(\w+),\s*(\w+)/\1\\.\2/' |
  sort -u | paste -sd'|'))\$"
count=$(grep -rhoE 'RC_GTEST_PROP\(' tests | wc -l)
failed=()
for ((i = 1; i <= n; ++i)); do
  seed=$(od -An -N8 -tu8 /dev/urandom | tr -d ' ')
  echo "== seed $i/$n: RC_PARAMS=\"seed=$seed max_success=$max_success\" ($count properties)"
  if ! RC_PARAMS="seed=$seed max_success=$max_success" \
      ctest --preset "$preset" -R "$regex" -j "$(nproc)" --output-on-failure >"/tmp/property_seeds.$$.log" 2>&1; then
    failed+=("$seed")
    grep -E "Failed|Falsifiable|RC_PARAMS|\*\*\*" "/tmp/property_seeds.$$.log" | head -40
  fi
done
rm -f "/tmp/property_seeds.$$.log"
if [[ ${#failed[@]} -gt 0 ]]; then
  echo "failing seeds (rerun one with RC_PARAMS=\"seed=S\" ctest --preset $preset -R '<test>'):"
  printf '  %s\n' "${failed[@]}"
  exit 1
fi
echo "all $n seeds passed"
