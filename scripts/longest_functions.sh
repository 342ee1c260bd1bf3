#!/bin/sh
# The N longest functions (lines, from universal-ctags' end field) and largest files under src/,
# include/ and tools/: scripts/longest_functions.sh [N] (default 15). Needs universal-ctags.
n=${1:-15}; cd "$(dirname "$0")/.." && ctags -R -x --c++-kinds=f --kinds-c++=f --fields=+ne --_xformat='%{end} %n %N %F' --languages=C++ src include tools 2>/dev/null | awk '$1 ~ /^[0-9]+$/ {print $1-$2+1, $4 ":" $2, $3}' | sort -rn | head -n "$n" && echo "--- largest files (lines)" && find src include tools -name '*.[ch]pp' | xargs wc -l | grep -v ' total$' | sort -rn | head -n "$n"
