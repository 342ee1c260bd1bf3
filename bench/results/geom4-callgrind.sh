#!/bin/bash
# Callgrind Ir per primary ray, jungle 1024^3 plain vs ssvdag (FILES_DIR/j1k.vdag, j1k-ss.vdag),
# 128^2 -j1, full collection: inclusive Ir of voxdag::render(), of the TBB tile bodies (traversal,
# beam, slot sum, colors, shading) and of hit_at (the slot sum of the hit), read from
# callgrind_annotate --inclusive=yes. libhwy is replaced by a stand-in valgrind can run (see
# docs/render.md). Usage: geom4-callgrind.sh BIN TAG [views...]
bin=$1; tag=$2; shift 2; out=${CG_OUT:-/work/tmp/geom4/cg}; files=${FILES_DIR:-/work/tmp/geom3}
views=${@:-front iso top close}
declare -A cam=(
 [front]="492.766,398.922,1885.521,492.766,398.922,512.000,0.000,1.000,-0.000"
 [iso]="1267.720,962.737,1288.933,606.590,301.607,627.803,0.000,1.000,-0.000"
 [top]="483.148,1679.259,595.148,483.148,512.000,595.148,0.000,0.000,-1.000"
 [close]="804.929,499.946,826.142,606.590,301.607,627.803,0.000,1.000,-0.000")
for f in j1k j1k-ss; do
  for v in $views; do
    LD_LIBRARY_PATH=/work/tmp/geom2/hwy valgrind --tool=callgrind \
      --callgrind-out-file=$out/$tag.$f.$v.out $bin render $files/$f.vdag -o $out/$tag.$f.$v.png \
      --camera ${cam[$v]} --width 128 --height 128 -j1 > $out/$tag.$f.$v.log 2>&1
    callgrind_annotate --inclusive=yes --threshold=100 $out/$tag.$f.$v.out > $out/$tag.$f.$v.ann 2>/dev/null
    a=$out/$tag.$f.$v.ann
    rd=$(grep ':voxdag::render(' $a | head -1 | awk '{gsub(",","",$1); print $1}')
    tiles=$(grep 'start_for<' $a | grep '::execute(' | head -1 | awk '{gsub(",","",$1); print $1}')
    hit=$(grep 'RayHit voxdag::render_detail::hit_at<' $a | head -1 | awk '{gsub(",","",$1); print $1}')
    echo "$tag $f $v $((rd/16384)) $((tiles/16384)) $((hit/16384))"
  done
done
