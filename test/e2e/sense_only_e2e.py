#!/usr/bin/python3
"""pbn-controller --sense-only against pbn-virtual-bench's interrogator (two processes, a real
TCP stream, LCM on this host): no CAN frame is sent, the straight needle is tared, then its shape
is streamed; the tip must be where the needle is held, and the LCM log must start with the run
record and carry the shapes.

  sense_only_e2e.py BUILD_DIR SOURCE_DIR PORT_BASE [OUT_DIR]"""
import json
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import bench_e2e  # noqa: E402  (the config writer and the protocol edits)
import lcmlog  # noqa: E402


def main():
    build, src, base = os.path.abspath(sys.argv[1]), os.path.abspath(sys.argv[2]), int(sys.argv[3])
    out = sys.argv[4] if len(sys.argv) > 4 else os.path.join(build, "e2e", "sense-only")
    os.makedirs(out, exist_ok=True)
    cfg = bench_e2e.write_config(src, out, base, edits=bench_e2e.ILLUMISENSE)
    apps = os.path.join(build, "apps")
    # Physical seconds at the fast config's 5x: the instrument outlives the monitor.
    vb = subprocess.Popen([os.path.join(apps, "pbn-virtual-bench"), "--config", cfg, "--out", out, "--quiet", "--max-s", "40"],
                          stdout=subprocess.DEVNULL, stderr=open(os.path.join(out, "vb.err"), "w"))
    log = os.path.join(out, "sense.lcmlog")
    ctl = subprocess.run([os.path.join(apps, "pbn-controller"), "--config", cfg, "--sense-only", "--depth-mm", "80", "--max-s", "20",
                          "--log", log, "--out", out], stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=120)
    vb.wait(timeout=60)
    fails = []
    if ctl.returncode != 0:
        fails.append("pbn-controller --sense-only exit %d: %s" % (ctl.returncode, ctl.stderr[-600:]))
    m = json.load(open(os.path.join(out, "sense_metrics.json")))
    v = json.load(open(os.path.join(out, "virtual_bench_metrics.json")))
    if not m["tared"]:
        fails.append("not tared")
    if m["shapes"] < 500:
        fails.append("%d shapes in 20 s at 50 Hz, expected at least 500" % m["shapes"])
    # Held straight at 80 mm from the entry (the scenario's start offset, 1.5 mm in x and y).
    err = ((m["tip_x_mm"] - 1.5) ** 2 + (m["tip_y_mm"] - 1.5) ** 2 + (m["tip_z_mm"] - 80.0) ** 2) ** 0.5
    if not err < 0.05:
        fails.append("the tip is %.3f mm from where the needle is held" % err)
    if v["depth_mm"] != 0.0:
        fails.append("the virtual needle moved to %.3f mm: something drove it" % v["depth_mm"])
    channels = [c for c, _ in lcmlog.events(log)]
    if not channels or channels[0] != "PBN_RUN_RECORD":
        fails.append("the LCM log does not start with PBN_RUN_RECORD (%s)" % (channels[:3],))
    if channels.count("PBN_NEEDLE_SHAPE") < 100:
        fails.append("%d PBN_NEEDLE_SHAPE messages in the log" % channels.count("PBN_NEEDLE_SHAPE"))
    print("sense-only: exit %d, %d samples, %d shapes, tip %.4f mm from the held pose, %d log messages (%s first); %s" % (
        ctl.returncode, m["samples"], m["shapes"], err, len(channels), channels[0] if channels else "none",
        "; ".join(fails) or "ok"))
    return 1 if fails else 0


if __name__ == "__main__":
    sys.exit(main())
