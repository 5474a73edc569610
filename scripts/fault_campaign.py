#!/usr/bin/python3
"""A seeded fault campaign beyond the e2e matrix: N runs of pbn-virtual-bench + pbn-controller
(5x time scale, real sockets), each with a random fault (kind, segment, EMCY code, depth,
duration) over random datagram impairments. Every run must end in the safe state within the
stated time and its LCM log must be complete up to and including the fault event (and the
safe-state event after it), with no telemetry dropped.

  scripts/fault_campaign.py [--runs N] [--seed S] [--build DIR] [--out DIR] [--port P]

Prints one line per run and a summary; exit 0 when every run passed. A run that failed while
either program's loop stalled is invalid and run again, as in test/e2e/bench_e2e.py. Reproducible: the
same seed draws the same schedule (the processes' timing still varies by a few ms)."""
import argparse
import os
import random
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "test", "e2e"))
import bench_e2e  # noqa: E402
import lcmlog  # noqa: E402

# Reaction limits [physical s] per kind (docs/bench.md); safe state after detection.
LIMITS = {"drive-fault": 0.05, "heartbeat-loss": 0.35, "interrogator-silence": 1.1, "bus-off": 0.05}
SAFE_LIMIT = {"drive-fault": 0.3, "heartbeat-loss": None, "interrogator-silence": 0.3, "bus-off": 0.8}
EMCY = ["2310", "3210", "4210", "7320", "8611", "5113", "6100"]


def draw(rng):
    kind = rng.choice(sorted(LIMITS))
    depth = round(rng.uniform(3.0, 40.0), 2)
    if kind == "drive-fault":
        spec = "drive-fault:%d:%s@depth=%s" % (rng.randint(1, 4), rng.choice(EMCY), depth)
    elif kind == "heartbeat-loss":
        spec = "heartbeat-loss:%d@depth=%s" % (rng.randint(1, 4), depth)
    elif kind == "bus-off":
        spec = "bus-off:%.2f@depth=%s" % (rng.uniform(0.1, 0.5), depth)
    else:
        spec = "interrogator-silence@depth=%s" % depth
    imp = ["--loss", "%.3f" % rng.uniform(0, 0.15), "--reorder", "%.3f" % rng.uniform(0, 0.05), "--duplicate", "%.3f" % rng.uniform(0, 0.05),
           "--seed", str(rng.randint(1, 10**6))]
    return kind, spec, imp


def run_one(i, kind, spec, imp, build, out, port):
    d = os.path.join(out, "run%03d" % i)
    os.makedirs(d, exist_ok=True)
    cfg = bench_e2e.write_config(ROOT, d, port)
    ctl_rc, _, c, v, _ = bench_e2e.launch(build, cfg, d, ["--stop-depth-mm", "50"], ["--fault", spec] + imp)
    log = os.path.join(d, "run.lcmlog")
    fails = []
    want = {4} if kind == "heartbeat-loss" else {3}
    if ctl_rc not in want:
        fails.append("exit %d, expected %s" % (ctl_rc, sorted(want)))
    if not v["drives_stopped"]:
        fails.append("a drive still moving")
    reaction = None
    if v["first_fault_t_s"] < 0 or c["fault_t_s"] < 0:
        fails.append("fault not injected or not detected")
    else:
        scale = bench_e2e.SCALE
        reaction = ((c["epoch_unix_s"] + c["fault_t_s"] / scale) - (v["epoch_unix_s"] + v["first_fault_t_s"] / scale)) * scale
        if reaction > LIMITS[kind]:
            fails.append("reaction %.3f s > %.3f s" % (reaction, LIMITS[kind]))
    if SAFE_LIMIT[kind] is not None and (c["safe_t_s"] < 0 or c["safe_t_s"] - c["fault_t_s"] > SAFE_LIMIT[kind]):
        fails.append("safe state after %.3f s" % (c["safe_t_s"] - c["fault_t_s"]))
    # The LCM log: the fault event, then the safe-state event, nothing dropped.
    evs = [lcmlog.event_t(p) for ch, p in lcmlog.events(log) if ch == "PBN_EVENT"]
    faults = [e for e in evs if e["severity"] == 2 and e["code"] not in ("safe-state", "safe-state-unconfirmed")]
    ends = [e for e in evs if e["code"] in ("safe-state", "safe-state-unconfirmed")]
    if not faults:
        fails.append("no fault event in the LCM log")
    if not ends or (faults and ends[-1]["t_s"] < faults[0]["t_s"]):
        fails.append("no safe-state event after the fault in the LCM log")
    if "0 dropped" not in open(os.path.join(d, "ctl.err")).read():
        fails.append("telemetry dropped")
    line = "run %3d  %-42s %-22s exit %d  reaction %s  safe %s  late %.1f/%.1f ms  %s" % (
        i, spec, faults[0]["code"] if faults else "-", ctl_rc, "%.3f s" % reaction if reaction is not None else "-",
        "%.3f s" % (c["safe_t_s"] - c["fault_t_s"]) if c["safe_t_s"] >= 0 else "unconfirmed", c["loop_max_late_ms"], v["loop_max_late_ms"],
        "ok" if not fails else "FAIL: " + "; ".join(fails))
    return not fails, line, c, v


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=12)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--build", default=os.path.join(ROOT, "build"))
    ap.add_argument("--out", default=None)
    ap.add_argument("--port", type=int, default=29000)
    a = ap.parse_args()
    out = a.out or os.path.join(a.build, "fault-campaign")
    rng = random.Random(a.seed)
    ok = 0
    for i in range(a.runs):
        kind, spec, imp = draw(rng)

        def attempt():  # a run that failed during a host stall is run again (bench_e2e.py)
            good, line, c, v = run_one(i, kind, spec, imp, os.path.abspath(a.build), out, a.port)
            print(line, flush=True)
            return good, c, v

        ok += bench_e2e.with_stall_retries("run %3d" % i, attempt)
    print("fault campaign (seed %d): %d of %d runs ended in the safe state within the stated time with a complete LCM log" % (a.seed, ok, a.runs))
    return 0 if ok == a.runs else 1


if __name__ == "__main__":
    sys.exit(main())
