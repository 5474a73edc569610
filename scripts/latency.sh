#!/usr/bin/env bash
# The executive's wake-up latency at 1 kHz beside cyclictest's on the same machine, one after the
# other (README "Real-time loop"). The executive runs the real bench: pbn-virtual-bench and
# pbn-controller at 1x on the Table II path to 34 mm (about 65 s); cyclictest then runs 60 s at
# the same priority (SCHED_FIFO 80, mlockall) and period.
#   scripts/latency.sh [OUT_DIR]     (needs a build; root or CAP_SYS_NICE for SCHED_FIFO)
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=${PBN_BUILD_DIR:-$root/build}
out=${1:-$build/latency}
mkdir -p "$out"
cfg=$root/config/virtual-bench.toml
"$build/apps/pbn-virtual-bench" --config "$cfg" --out "$out" --quiet &
vb=$!
sleep 0.2
"$build/apps/pbn-controller" --config "$cfg" --auto-start --stop-depth-mm 34 --out "$out" </dev/null >/dev/null 2>"$out/controller.err"
wait $vb
grep "pbn-controller: loop" "$out/controller.err" | sed 's/^pbn-controller: //'
grep -q "SCHED_FIFO priority 80 refused" "$out/controller.err" && echo "(the executive ran SCHED_OTHER: see $out/controller.err)"
cyclictest -m -p80 -i1000 -l60000 -q -h 20000 > "$out/cyclictest.txt"
/usr/bin/python3 - "$out/cyclictest.txt" <<'PY'
import sys
bins = {}
total = 0
mx = 0
for line in open(sys.argv[1]):
    if line.startswith("#"):
        if line.startswith("# Max Latencies:"):
            mx = int(line.split(":")[1])
        continue
    parts = line.split()
    if len(parts) >= 2 and parts[0].isdigit():
        bins[int(parts[0])] = int(parts[1]); total += int(parts[1])
def q(p):
    acc = 0
    for us in sorted(bins):
        acc += bins[us]
        if acc >= p * total:
            return us
    return mx
print("cyclictest: %d cycles, wake-up latency median %d us, p99 %d us, p99.9 %d us, max %d us" % (total, q(0.5), q(0.99), q(0.999), mx))
PY
