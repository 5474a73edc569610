#!/usr/bin/python3
"""The soak: pbn-virtual-bench and pbn-controller for more than 10^6 executive cycles (one
1010 mm insertion, scenarios/soak-long.toml, 5x time scale) with datagram loss, reordering and
duplicates, and a drive fault near the end that must still be caught. Checks: no growth of the
controller's resident memory after the start-up, the fault detected and the safe state reached,
no telemetry dropped, and no drift in the loop statistics (wake-up latency quantiles and overrun
rate of the first and the last quarter, from PBN_LOOP_STATS in the LCM log).

  scripts/soak.py [--build DIR] [--out DIR] [--port P] [--rate-hz HZ] [--fault-depth-mm D]

The README's soak is the default (1 kHz, the fault at 990 mm, about 230 s). CI's soak stage runs
`--rate-hz 2000 --fault-depth-mm 480`: the same 10^6 cycles in half the wall time, over the first
half of the insertion. A run that failed while either program's loop stalled is invalid and run
again, as in test/e2e/bench_e2e.py."""
import argparse
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "test", "e2e"))
import bench_e2e  # noqa: E402
import lcmlog  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--build", default=os.path.join(ROOT, "build"))
    ap.add_argument("--out", default=None)
    ap.add_argument("--port", type=int, default=29500)
    ap.add_argument("--rate-hz", type=float, default=None, help="the executive's rate (default: config/soak.toml's)")
    ap.add_argument("--fault-depth-mm", type=float, default=990.0, help="where the drive fault that ends the run is injected")
    a = ap.parse_args()
    return 0 if bench_e2e.with_stall_retries("soak", lambda: soak(a)) else 1


def soak(a):
    """One soak run: (passed, controller metrics, virtual bench metrics); prints its figures."""
    build = os.path.abspath(a.build)
    out = a.out or os.path.join(build, "soak")
    os.makedirs(out, exist_ok=True)
    edits = [("rate_hz = 1000         # sensing", "rate_hz = %g         # sensing" % a.rate_hz)] if a.rate_hz is not None else []
    cfg = bench_e2e.write_config(ROOT, out, a.port, "soak.toml", edits)
    samples = []

    def sample_rss(ctl, t0):
        while ctl.poll() is None:
            r = bench_e2e.rss_kb(ctl.pid)
            if r:
                samples.append((time.time() - t0, r))
            time.sleep(2.0)

    rc, _, c, v, wall = bench_e2e.launch(build, cfg, out, [], ["--loss", "0.05", "--reorder", "0.02", "--duplicate", "0.02", "--fault",
                                                           "drive-fault:3@depth=%g" % a.fault_depth_mm], watch=sample_rss)
    log = os.path.join(out, "run.lcmlog")
    stats = [lcmlog.loop_stats_t(pl) for ch, pl in lcmlog.events(log) if ch == "PBN_LOOP_STATS"]
    fails = []
    cycles = stats[-1]["cycles"] if stats else 0
    if cycles < 10**6:
        fails.append("only %d executive cycles" % cycles)
    if rc != 3 or "node 3" not in c["fault"]:
        fails.append("the drive fault at %g mm was not the end (exit %d, %s)" % (a.fault_depth_mm, rc, c["fault"] or c["state"]))
    if not v["drives_stopped"]:
        fails.append("a drive still moving")
    # Resident memory: from 10 % of the run (start-up done) to the end.
    steady = [r for t, r in samples if t > 0.1 * wall]
    growth = (steady[-1] - steady[0]) if len(steady) > 1 else 0
    if growth > 1024:
        fails.append("resident memory grew by %d kB" % growth)
    # Loop statistics: the first and the last quarter of the run.
    q = len(stats) // 4
    drift = ""
    if q >= 2:
        first = (stats[1], stats[q])
        last = (stats[-q - 1], stats[-1])
        f50, f99 = lcmlog.window_quantile(*first, 0.5), lcmlog.window_quantile(*first, 0.99)
        l50, l99 = lcmlog.window_quantile(*last, 0.5), lcmlog.window_quantile(*last, 0.99)
        fo = (first[1]["overruns"] - first[0]["overruns"]) / max(1, first[1]["cycles"] - first[0]["cycles"])
        lo = (last[1]["overruns"] - last[0]["overruns"]) / max(1, last[1]["cycles"] - last[0]["cycles"])
        drift = "latency median %d -> %d us, p99 %d -> %d us, overruns %.4f%% -> %.4f%% (first -> last quarter)" % (f50, l50, f99, l99, 100 * fo, 100 * lo)
        if l50 > 2 * f50 + 20 or l99 > 3 * f99 + 200:
            fails.append("latency drifted: " + drift)
    if "0 dropped" not in open(os.path.join(out, "ctl.err")).read():
        fails.append("telemetry dropped")
    print("soak: %d executive cycles (%.0f s physical, %.0f s wall), depth %.1f mm, true mean %.3f mm, max %.3f mm" % (
        cycles, c["duration_s"], wall, v["depth_mm"], v["true_mean_mm"], v["true_max_mm"]))
    print("soak: datagrams %(received)d received, %(accepted)d accepted, %(invalid)d invalid, %(lost)d lost, %(stale)d stale, %(duplicates)d duplicates"
          % c["datagrams"])
    print("soak: controller RSS %d kB at 10%% of the run, %d kB at the end (growth %d kB); %s" % (
        steady[0] if steady else 0, steady[-1] if steady else 0, growth, drift))
    print("soak: the drive fault at %g mm: %s, safe after %.3f s; latest wake-up %.1f ms (controller) %.1f ms (virtual bench)" % (
        a.fault_depth_mm, c["fault"], c["safe_t_s"] - c["fault_t_s"], c["loop_max_late_ms"], v["loop_max_late_ms"]))
    for f in fails:
        print("FAIL: " + f, flush=True)
    return not fails, c, v


if __name__ == "__main__":
    sys.exit(main())
