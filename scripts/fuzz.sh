#!/usr/bin/env bash
# Builds the libFuzzer targets (clang-19, ASan+UBSan, build/fuzz) and runs each for a given time.
# Usage: scripts/fuzz.sh [--time SECONDS] [--jobs N] [--no-build] [TARGET...]
#   --time   seconds per target (default 60)
#   --jobs   targets run at once (default 1); each run is nice -n 19
#   TARGET   fuzz_vox fuzz_ply fuzz_binvox fuzz_vdag fuzz_codec_raw fuzz_codec_bc1 fuzz_codec_vbr
#            fuzz_codec_palette fuzz_codec_image fuzz_codec_block fuzz_block fuzz_roundtrip fuzz_gltf
#            (default: all; fuzz/CMakeLists.txt lists them)
# Corpora, seeds, logs and crash inputs live outside the repository, under $VOXDAG_FUZZ_DIR
# (default /tmp/voxdag-fuzz): corpus/<target> grows from run to run, seeds/<target> is rebuilt
# from tests/data and ../shared/data (small files only) each time. Prints, per target, the
# executions, the corpus size and the crashes (crash, timeout = one input running over 60 s, oom =
# over 2 GiB, leak); exits 1 when a target found one. Needs clang-19 and libclang-rt-19-dev (scripts/bootstrap.sh --with-fuzz).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
seconds=60
jobs=1
build=1
targets=()
while (($#)); do
  case "$1" in
    --time) seconds="$2"; shift 2 ;;
    --jobs) jobs="$2"; shift 2 ;;
    --no-build) build=0; shift ;;
    -h|--help) sed -n '2,13p' "$0"; exit 0 ;;
    -*) echo "fuzz.sh: unknown option $1" >&2; exit 2 ;;
    *) targets+=("$1"); shift ;;
  esac
done
all=(fuzz_vox fuzz_ply fuzz_binvox fuzz_vdag fuzz_codec_raw fuzz_codec_bc1 fuzz_codec_vbr
  fuzz_codec_palette fuzz_codec_image fuzz_codec_block fuzz_block fuzz_roundtrip fuzz_gltf)
((${#targets[@]})) || targets=("${all[@]}")
for t in "${targets[@]}"; do
  [[ " ${all[*]} " == *" $t "* ]] || { echo "fuzz.sh: unknown target $t (known: ${all[*]})" >&2; exit 2; }
done

bdir=$root/build/fuzz
work=${VOXDAG_FUZZ_DIR:-/tmp/voxdag-fuzz}
if ((build)); then
  cmake -S . -B "$bdir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER=clang++-19 \
    -DVOXDAG_FUZZ=ON -DVOXDAG_BUILD_TESTS=OFF -DVOXDAG_BUILD_BENCH=OFF >/dev/null
  cmake --build "$bdir" --target "${targets[@]}" fuzz_seeds -j "$(nproc)"
fi

# Seeds: copied (never linked) so that nothing under the repository or ../shared changes.
shared=$root/../shared/data
seed_files() {  # target -> candidate seed files, small ones only
  case "$1" in
    fuzz_vox) find "$root/tests/data" "$shared/vox" -name '*.vox' -size -100k 2>/dev/null ;;
    fuzz_ply) find "$root/tests/data" "$shared/mesh/small" -name '*.ply' -size -100k 2>/dev/null ;;
    fuzz_binvox) find "$root/tests/data" "$shared/mesh/small" -name '*.binvox' -size -100k 2>/dev/null ;;
    fuzz_vdag) find "$root/tests/data" -name '*.vdag' -size -100k ;;
    fuzz_gltf) find "$root/tests/data" "$shared/mesh/small" \( -name '*.glb' -o -name '*.gltf' \) \
      -size -100k 2>/dev/null ;;
  esac
}
rm -rf "$work/seeds"
mkdir -p "$work/seeds"
"$bdir/fuzz/fuzz_seeds" "$work/seeds" >/dev/null
for t in "${targets[@]}"; do
  mkdir -p "$work/seeds/$t" "$work/corpus/$t" "$work/artifacts/$t" "$work/logs"
  # `|| true`: without ../shared, find fails, which would end the script (set -e, pipefail).
  { seed_files "$t" || true; } | while read -r f; do cp "$f" "$work/seeds/$t/$(basename "$f")"; done
done
# Valid PLY point clouds (the test data holds only rejected ones).
ply=$work/seeds/fuzz_ply
mkdir -p "$ply"
printf 'ply\nformat ascii 1.0\nelement vertex 3\nproperty int x\nproperty int y\nproperty int z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n0 0 0 255 0 0\n1 2 3 0 255 0\n7 7 7 1 2 3\n' >"$ply/ascii_int.ply"
printf 'ply\nformat ascii 1.0\ncomment float cloud\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nproperty float r\nproperty float g\nproperty float b\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n0.5 1e-3 -2 0.1 0.2 0.3\n-1.25 3 4 1 1 1\n' >"$ply/ascii_float.ply"
python3 - "$ply" <<'PY'
import struct, sys
d = sys.argv[1]
for fmt, e in (("binary_little_endian", "<"), ("binary_big_endian", ">")):
    head = (f"ply\nformat {fmt} 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
            "property float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n"
            "end_header\n").encode()
    body = b"".join(struct.pack(e + "fffBBB", i, 2 * i, 0.5 * i, 10 * i, 20, 30) for i in range(4))
    open(f"{d}/{fmt}.ply", "wb").write(head + body)
PY

find_crashes() {  # libFuzzer's crash, timeout, oom and leak inputs (not its slow-unit reports)
  find "$work/artifacts/$1" -type f \( -name 'crash-*' -o -name 'timeout-*' -o -name 'oom-*' \
    -o -name 'leak-*' \)
}

run_one() {
  local t=$1 log=$work/logs/$1.log
  rm -f "$work/artifacts/$t"/*
  local start=$SECONDS
  set +e
  nice -n 19 "$bdir/fuzz/$t" -max_total_time="$seconds" -timeout=60 -report_slow_units=60 -rss_limit_mb=2048 \
    -print_final_stats=1 -artifact_prefix="$work/artifacts/$t/" \
    "$work/corpus/$t" "$work/seeds/$t" >"$log" 2>&1
  local rc=$?
  set -e
  local execs
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  local crashes
  crashes=$(find_crashes "$t" | wc -l)
  printf '%-16s %7d %12s %9d %8d %4d\n' "$t" $((SECONDS - start)) "${execs:-?}" \
    "$(find "$work/corpus/$t" -type f | wc -l)" "$crashes" "$rc" >"$work/logs/$t.row"
}

echo "fuzz.sh: ${#targets[@]} targets, ${seconds} s each, $jobs at once; corpora under $work"
running=0
for t in "${targets[@]}"; do
  run_one "$t" &
  running=$((running + 1))
  if ((running >= jobs)); then
    wait -n || true
    running=$((running - 1))
  fi
done
wait || true

printf '%-16s %7s %12s %9s %8s %4s\n' target seconds executions corpus crashes rc
status=0
for t in "${targets[@]}"; do
  cat "$work/logs/$t.row"
  if [[ -n "$(find_crashes "$t")" ]]; then
    status=1
    find_crashes "$t" | sed 's/^/  crash input: /'
    grep -m1 -E 'ERROR: |fuzz check failed|runtime error' "$work/logs/$t.log" | sed 's/^/  /' || true
  fi
done
exit "$status"
