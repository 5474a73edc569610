#!/usr/bin/env bash
# Takes docs/live-view.png: scripts/live_view.py in a window under Xvfb, fed by pbn-igtl while the
# demo's bench run (build/demo/bench/run.lcmlog, written by scripts/pbn demo) is replayed into it
# with lcm-logplayer, grabbed from the X server two thirds into the replay. Needs a build (scripts/pbn
# build). Installs xvfb, x11-apps and netpbm when missing.
#   scripts/live-view-screenshot.sh [LOG] [OUT.png]
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=${PBN_BUILD_DIR:-$root/build}
log=${1:-$build/demo/bench/run.lcmlog}
out=${2:-$root/docs/live-view.png}
[ -f "$log" ] || { echo "live-view-screenshot: $log not found (run scripts/pbn demo)" >&2; exit 1; }
[ -x "$build/apps/pbn-igtl" ] || { echo "live-view-screenshot: $build/apps/pbn-igtl not found (run scripts/pbn build)" >&2; exit 1; }
need=()
for p in xvfb x11-apps netpbm; do dpkg-query -W -f='${Status}' $p 2>/dev/null | grep -q "ok installed" || need+=($p); done
[ ${#need[@]} -eq 0 ] || DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${need[@]}" >/dev/null
url="udpm://239.255.76.67:7698?ttl=0"   # a port of its own, so a running bench is not disturbed
port=18946
tmp=$(mktemp -d)
export DISPLAY=:96
Xvfb $DISPLAY -screen 0 1200x800x24 >/dev/null 2>&1 &
xvfb=$!
server="" view=""
player=""
trap 'kill $xvfb $server $view $player 2>/dev/null || true; rm -rf "$tmp"' EXIT
sleep 1
"$build/apps/pbn-igtl" --port $port --lcm-url "$url" --quiet >/dev/null &
server=$!
sleep 0.5
MPLBACKEND=TkAgg /usr/bin/python3 "$root/scripts/live_view.py" --port $port --idle-exit 30 --summary "$tmp/view.json" >"$tmp/view.log" 2>&1 &
view=$!
sleep 3
span=$(/usr/bin/python3 -c "import sys; sys.path.insert(0, sys.argv[1]); import lcmlog; print(lcmlog.span_s(sys.argv[2]))" \
  "$root/test/e2e" "$log")   # the log's span [s]
lcm-logplayer -s 4 -l "$url" "$log" >/dev/null &
player=$!
sleep "$(/usr/bin/python3 -c "print($span / 4 * 2 / 3)")"
xwd -root -silent | xwdtopnm 2>/dev/null | pnmtopng > "$out"
echo "wrote $out"
