#!/bin/bash
# Callgrind with the cache simulator on the traversal alone (voxdag_render_ir's trace_image: beam
# pre-pass, walk, slot sums; no colors), plain vs the stored variant on the same rays, one thread.
# Per (form, view): events per primary ray of the collected part, for two simulated caches:
#   L2 = D1 48 KiB 12-way + LL 1 MiB 16-way; L3 = D1 48 KiB 12-way + LL 32 MiB 16-way
# (the development VM's AMD EPYC, Zen 5: 48 KiB L1d, 1 MiB L2 per core, 32 MiB L3), and
# hit_at's share (the slot sum of the hit: its self events summed over the files inlined into it). Usage:
#   geom6-callgrind.sh BIN TAG PLAIN.vdag VARIANT.vdag SIZE [views...]
# Output columns: TAG form view Ir/ray Dr/ray D1mr/ray LL1M-mr/ray LL32M-mr/ray hit_at-Ir/ray
#   hit_at-D1mr/ray hit_at-LL1M-mr/ray (misses with 2 decimals)
# RECOMPUTE=1 prints the tables from the .ann files of an earlier run with the same TAG.
# libhwy is replaced by the stand-in valgrind can run (rdtscp -> rdtsc; nop), see docs/render.md.
bin=$1; tag=$2; plain=$3; variant=$4; size=$5; shift 5
out=${CG_OUT:-/work/tmp/geom6/cg}; mkdir -p "$out"
views=${@:-front top}
up=${UP:-y}
rays=$((size * size))
ev() {  # column $2 (1-based event index) of the totals line of annotate file $1
  grep 'PROGRAM TOTALS' "$1" | sed 's/([^)]*)//g' | awk -v c="$2" '{gsub(",","",$c); print $c}'
}
fn() {  # inclusive events of hit_at: column $2
  grep 'RayHit voxdag::render_detail::hit_at<' "$1" | grep -v '[0-9]x)' | sed 's/([^)]*)//g' |
    awk -v c="$2" '{gsub(",","",$c); if ($c != ".") s += $c} END {print s + 0}'
}
for v in $views; do
  for f in plain packed; do
    for ll in 1M 32M; do
      [ -n "$RECOMPUTE" ] && continue  # the tables again from the .ann files of an earlier run
      case $ll in 1M) llcfg=1048576,16,64;; 32M) llcfg=33554432,16,64;; esac
      o=$out/$tag.$f.$v.$ll
      LD_LIBRARY_PATH=/work/tmp/geom2/hwy nice -n 10 valgrind --tool=callgrind --cache-sim=yes \
        --I1=32768,8,64 --D1=49152,12,64 --LL=$llcfg --toggle-collect='*trace_image*' \
        --callgrind-out-file=$o.out "$bin/voxdag_render_ir" "$plain" "$variant" --form $f \
        --view $v --size $size --up $up > $o.log 2>&1
      callgrind_annotate --threshold=100 $o.out > $o.ann 2>/dev/null
    done
    a=$out/$tag.$f.$v.1M.ann; b=$out/$tag.$f.$v.32M.ann
    # events: Ir Dr Dw I1mr D1mr D1mw ILmr DLmr DLmw
    echo "$tag $f $v $(( $(ev $a 1) / rays )) $(( $(ev $a 2) / rays )) \
$(awk "BEGIN{printf \"%.2f\", $(ev $a 5)/$rays}") $(awk "BEGIN{printf \"%.2f\", $(ev $a 8)/$rays}") \
$(awk "BEGIN{printf \"%.2f\", $(ev $b 8)/$rays}") $(( $(fn $a 1) / rays )) \
$(awk "BEGIN{printf \"%.2f\", $(fn $a 5)/$rays}") $(awk "BEGIN{printf \"%.2f\", $(fn $a 8)/$rays}")"
  done
done
