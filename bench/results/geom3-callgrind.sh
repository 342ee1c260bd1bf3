#!/bin/bash
# Callgrind Ir per ray inside voxdag::render(), jungle 1024^3 plain vs ssvdag, 128^2 -j1, 4 views.
# Usage: cg.sh BIN_DIR TAG
bin=$1; tag=$2; out=/work/tmp/geom3/cg
declare -A cam=(
 [front]="492.766,398.922,1885.521,492.766,398.922,512.000,0.000,1.000,-0.000"
 [iso]="1267.720,962.737,1288.933,606.590,301.607,627.803,0.000,1.000,-0.000"
 [top]="483.148,1679.259,595.148,483.148,512.000,595.148,0.000,0.000,-1.000"
 [close]="804.929,499.946,826.142,606.590,301.607,627.803,0.000,1.000,-0.000")
for f in j1k j1k-ss; do
  for v in front iso top close; do
    LD_LIBRARY_PATH=/work/tmp/geom2/hwy valgrind --tool=callgrind --collect-atstart=no --toggle-collect='voxdag::render(*' \
      --callgrind-out-file=$out/$tag.$f.$v.out $bin/voxdag-full render /work/tmp/geom3/$f.vdag -o $out/$tag.$f.$v.png \
      --camera ${cam[$v]} --width 128 --height 128 -j1 > $out/$tag.$f.$v.log 2>&1
    ir=$(grep -m1 '^summary:\|^totals:' $out/$tag.$f.$v.out | awk '{print $2}')
    echo "$tag $f $v $ir $(echo "$ir / 16384" | bc)"
  done
done
