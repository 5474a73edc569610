#!/usr/bin/python3
"""pbn-controller --drives-only against pbn-virtual-bench's drives (two processes, CAN over UDP,
LCM on this host), the operator at the console: after homing, "jog 2 1.5" moves segment 2 alone,
a jog past the software limit is refused and moves nothing, "jog 2 -1.5" brings it back, and
"stop" ends the session with every drive released ("switch on disabled", none faulted).

  drives_only_e2e.py BUILD_DIR SOURCE_DIR PORT_BASE [OUT_DIR]"""
import json
import os
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import bench_e2e  # noqa: E402  (the config writer and the console)


def main():
    build, src, base = os.path.abspath(sys.argv[1]), os.path.abspath(sys.argv[2]), int(sys.argv[3])
    out = sys.argv[4] if len(sys.argv) > 4 else os.path.join(build, "e2e", "drives-only")
    os.makedirs(out, exist_ok=True)
    cfg = bench_e2e.write_config(src, out, base)
    apps = os.path.join(build, "apps")
    vb = subprocess.Popen([os.path.join(apps, "pbn-virtual-bench"), "--config", cfg, "--out", out, "--quiet"],
                          stdout=subprocess.DEVNULL, stderr=open(os.path.join(out, "vb.err"), "w"))
    time.sleep(0.1)
    err = os.path.join(out, "ctl.err")
    ctl = subprocess.Popen([os.path.join(apps, "pbn-controller"), "--config", cfg, "--drives-only", "--out", out, "--max-s", "200"],
                           stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=open(err, "w"), text=True)
    script = [(r"\bhomed\b", "jog 2 1.5"), (r"jogged .*segment 2 at 1\.4", "jog 1 -40"), (r"jog-refused", "jog 2 -1.5"),
              (r"jogged .*segment 2 at 0\.0", "stop")]
    bench_e2e.console_watch(err, script)(ctl, time.time())
    rc = ctl.wait(timeout=120)
    vb_rc = vb.wait(timeout=60)
    fails = []
    if rc != 0:
        fails.append("pbn-controller --drives-only exit %d: %s" % (rc, open(err).read()[-600:]))
    m = json.load(open(os.path.join(out, "drives_metrics.json")))
    v = json.load(open(os.path.join(out, "virtual_bench_metrics.json")))
    if m["jogs"] != 2 or m["jogs_refused"] != 1:
        fails.append("%d jogs and %d refused, expected 2 and 1" % (m["jogs"], m["jogs_refused"]))
    if any(d["phase"] != "released" for d in m["drives"]):
        fails.append("links at the end: %s" % [d["phase"] for d in m["drives"]])
    if any(abs(d["from_home_mm"]) > 0.02 for d in m["drives"]):
        fails.append("not back at home: %s" % [d["from_home_mm"] for d in m["drives"]])
    if vb_rc != 0 or v["drives_faulted"] or any(s.strip() != "switch on disabled" for s in v["drive_states"].split(",")):
        fails.append("virtual bench exit %d, drives %s" % (vb_rc, v["drive_states"]))
    deepest = v["insertions"][0]["depth_mm"]
    if not 1.4 < deepest < 1.6:
        fails.append("the virtual needle went to %.3f mm, expected the 1.5 mm jog" % deepest)
    if not v["depth_mm"] < 0.05:
        fails.append("the virtual needle ends at %.3f mm, expected back at the entry" % v["depth_mm"])
    print("drives-only: exit %d, %d jogs, %d refused, drives %s, the needle to %.3f mm and back to %.3f mm; %s" % (
        rc, m["jogs"], m["jogs_refused"], v["drive_states"], deepest, v["depth_mm"], "; ".join(fails) or "ok"))
    return 1 if fails else 0


if __name__ == "__main__":
    sys.exit(main())
