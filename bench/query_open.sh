#!/usr/bin/env bash
# query_open.sh — the cost of opening a .vdag for one query: `voxdag query FILE X Y Z` run by one
# or two voxdag binaries, alternating, RUNS times each after one warm-up run (page cache warm),
# medians of wall time and peak RSS (GNU time). Compare binaries in the same run only.
#   bench/query_open.sh FILE X Y Z BIN [BIN2]   (RUNS=7 by default)
set -euo pipefail
file=$1 x=$2 y=$3 z=$4
shift 4
runs=${RUNS:-7}
bins=("$@")
median() { sort -g | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}'; }
declare -A wall rss
for b in "${bins[@]}"; do "$b" query "$file" "$x" "$y" "$z" >/dev/null; done  # warm-up
for ((i = 0; i < runs; ++i)); do
  for b in "${bins[@]}"; do
    t0=$(date +%s%N)
    out=$( { /usr/bin/time -f "%M" "$b" query "$file" "$x" "$y" "$z" >/dev/null; } 2>&1 | tail -n 1)
    t1=$(date +%s%N)
    wall[$b]+="$(( (t1 - t0) / 1000000 ))"$'\n'
    rss[$b]+="$out"$'\n'
  done
done
echo "file $(basename "$file") ($(stat -c %s "$file") bytes), query $x $y $z, $runs runs, load $(cut -d' ' -f1-3 /proc/loadavg)"
echo "| binary | median wall ms | median peak RSS MiB |"
echo "|---|---:|---:|"
for b in "${bins[@]}"; do
  w=$(printf '%s' "${wall[$b]}" | median)
  r=$(printf '%s' "${rss[$b]}" | median)
  printf '| %s | %s | %.1f |\n' "$b" "$w" "$(echo "$r / 1024" | bc -l)"
done
