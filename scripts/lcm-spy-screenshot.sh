#!/usr/bin/env bash
# Takes docs/lcm-spy.png: lcm-spy under Xvfb, decoding pbn's channels from a logged bench run
# played back with lcm-logplayer. Needs a build (scripts/pbn build) and a log (scripts/pbn demo
# writes build/demo/bench/run.lcmlog). Installs xvfb, x11-apps, netpbm and xdotool when missing.
#   scripts/lcm-spy-screenshot.sh [LOG] [OUT.png]
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=${PBN_BUILD_DIR:-$root/build}
log=${1:-$build/demo/bench/run.lcmlog}
out=${2:-$root/docs/lcm-spy.png}
jar=$build/lcmtypes/pbn_lcmtypes.jar
[ -f "$log" ] || { echo "lcm-spy-screenshot: $log not found (run scripts/pbn demo)" >&2; exit 1; }
[ -f "$jar" ] || { echo "lcm-spy-screenshot: $jar not found (run scripts/pbn build)" >&2; exit 1; }
need=()
for p in xvfb x11-apps netpbm xdotool; do dpkg-query -W -f='${Status}' $p 2>/dev/null | grep -q "ok installed" || need+=($p); done
[ ${#need[@]} -eq 0 ] || DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${need[@]}" >/dev/null
url="udpm://239.255.76.67:7699?ttl=0"   # a port of its own, so a running bench is not disturbed
export DISPLAY=:97
Xvfb $DISPLAY -screen 0 1280x800x24 >/dev/null 2>&1 &
xvfb=$!
trap 'kill $xvfb $spy $player 2>/dev/null || true' EXIT
sleep 1
CLASSPATH="$jar:/usr/share/java/lcm.jar:/usr/share/java/jchart2d.jar" JAVA_TOOL_OPTIONS=-XX:+IgnoreUnrecognizedVMOptions \
  lcm-spy --lcm-url="$url" >/tmp/lcm-spy.log 2>&1 &
spy=$!
sleep 4
lcm-logplayer --lcm-url="$url" "$log" >/dev/null 2>&1 &
player=$!
sleep 6
# Maximise the spy window so every channel row shows.
wid=$(xdotool search --name "LCM Spy" | head -1 || true)
[ -n "$wid" ] && xdotool windowsize "$wid" 1280 800 windowmove "$wid" 0 0 && sleep 1
# Open the decoded view of PBN_CONTROLLER (the first row): every field of controller_state_t.
xdotool mousemove 60 27 click --repeat 2 --delay 120 1
sleep 2
# Below the channel list, so that both show.
for w in $(xdotool search --name "PBN_CONTROLLER" 2>/dev/null); do xdotool windowmove "$w" 0 140 windowsize "$w" 1280 660; done
sleep 2
xwd -root -silent | xwdtopnm 2>/dev/null | pnmtopng > "$out"
echo "wrote $out"
