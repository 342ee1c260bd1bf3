#!/usr/bin/env bash
# Times the browser viewer on one file: `voxdag view` start to a listening server, page load to
# the first frame, and N frames at WIDTHxHEIGHT in headless chromium (SwiftShader unless the
# browser finds a GPU), plus a screenshot with the overlay.
#   bench/web_view.sh FILE.vdag [WIDTH HEIGHT FRAMES OUT.png] (defaults 1280 720 10 viewer.png)
# at full resolution (res=1); VIEW_HASH adds to the URL hash, e.g. VIEW_HASH='camera=...&fov=50'.
# Prints one JSON line per stage; docs/web.md has the figures.
set -euo pipefail
file=$1 W=${2:-1280} H=${3:-720} N=${4:-10} out=${5:-viewer.png}
here=$(cd "$(dirname "$0")/.." && pwd)
voxdag=${VOXDAG:-$here/build/release/bin/voxdag}
tmp=$(mktemp -d)
t0=$(date +%s.%N)
"$voxdag" view "$file" --port 0 >"$tmp/view.log" 2>&1 &
pid=$!
trap 'kill $pid 2>/dev/null || true; rm -rf "$tmp"' EXIT
url=""
until [[ -n "$url" ]]; do
  url=$(grep -o 'http://127.0.0.1:[0-9]*/' "$tmp/view.log" || true)
  kill -0 $pid 2>/dev/null || { cat "$tmp/view.log"; exit 1; }
  [[ -n "$url" ]] || sleep 0.01
done
t1=$(date +%s.%N)
echo "{\"file\": \"$file\", \"server_ready_s\": $(echo "$t1 - $t0" | bc), \"log\": \"$(head -2 "$tmp/view.log" | tr '\n' ' ')\"}"
printf '{"width": %d, "height": %d, "timeout_s": 300, "jobs": [{"url": "%s#res=1%s", "out": "%s", "bench": %d}]}\n' \
  "$W" "$H" "$url" "${VIEW_HASH:+&$VIEW_HASH}" "$out" "$N" >"$tmp/jobs.json"
node "$here/tests/web/cdp_shot.mjs" "$tmp/jobs.json"
echo "{\"load_average\": \"$(cut -d' ' -f1-3 /proc/loadavg)\"}"
