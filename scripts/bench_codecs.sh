#!/usr/bin/env bash
# Rate-distortion benchmark of every color codec (docs/benchmarks.md, "Color codecs").
#
# Usage: scripts/bench_codecs.sh [BUILD_DIR]   (default build/release; needs voxdag and
#        voxdag_bench_codecs built there)
# Voxelizes ../shared/data/mesh/{jungle,steampunk-robot} at 1024^3 once into a cache folder
# (VOXDAG_BENCH_CACHE, default /tmp/voxdag-bench-cache), then runs voxdag_bench_codecs --images --block
# on them and three .vox scenes, leaf colors and all levels, at nice 19. Writes
# bench/results/codecs-{leaf,mips}.{md,json} and one rate-distortion plot per scene,
# bench/results/codecs-rd-SCENE.png and bench/results/codecs-summary.md (defaults and bits at
# 38.5 dB; python3-matplotlib, installed with apt-get when missing).
# About 15 minutes on a 2-core machine.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${1:-build/release}
CACHE=${VOXDAG_BENCH_CACHE:-/tmp/voxdag-bench-cache}
RUNS=${VOXDAG_BENCH_RUNS:-3}
DATA=../shared/data
OUT=bench/results
mkdir -p "$CACHE" "$OUT"

scenes=()
for s in jungle steampunk-robot; do
  vdag="$CACHE/$s-1024.vdag"
  if [[ ! -f "$vdag" ]]; then
    echo "voxelizing $s at 1024^3 -> $vdag"
    nice -n 19 "$BUILD/bin/voxdag" build -q "$DATA/mesh/$s/scene.gltf" -r 1024 --codec raw -o "$vdag" >/dev/null
  fi
  scenes+=("$vdag")
done
for s in scene_store8 scene_church1 obj_house3; do scenes+=("$DATA/vox/mmmm/$s.vox"); done

for kind in leaf mips; do
  flag=()
  [[ $kind == mips ]] && flag=(--mips)
  echo "== $kind colors"
  {
    echo "<!-- scripts/bench_codecs.sh $(date -u +%Y-%m-%d), runs=$RUNS, $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg) -->"
    nice -n 19 "$BUILD/bin/voxdag_bench_codecs" "${flag[@]}" --images --block --runs "$RUNS" \
      --json "$OUT/codecs-$kind.json" "${scenes[@]}"
  } | tee "$OUT/codecs-$kind.md.tmp"
  mv "$OUT/codecs-$kind.md.tmp" "$OUT/codecs-$kind.md"
done

PY=${PYTHON:-/usr/bin/python3}  # Debian's python, where python3-matplotlib installs
if ! "$PY" -c "import matplotlib" 2>/dev/null; then
  SUDO=""
  [[ $(id -u) -ne 0 ]] && SUDO="sudo"
  $SUDO apt-get install -y -qq --no-install-recommends python3-matplotlib
fi
"$PY" bench/plot_codecs.py "$OUT/codecs-leaf.json" "$OUT/codecs-mips.json" --out "$OUT" \
  --summary "$OUT/codecs-summary.md"
