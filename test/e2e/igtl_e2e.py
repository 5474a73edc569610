#!/usr/bin/python3
"""pbn-igtl between real processes, live and replayed. igtl_probe is a client built from the
OpenIGTLink library. Live: pbn-igtl on the bench's LCM and a probe connected while a short bench
run (pbn-virtual-bench and pbn-controller, to 25 mm) goes on; the probe measures the latency from
each shape's time stamp to its TRANSFORM. Replayed: a second pbn-igtl on its own LCM URL and TCP
port, a probe connected, lcm-logplayer replaying the run's log into it; that probe also sends a
POINT "pbn_target", which must come back through PBN_TARGET on LCM. Both probes check the path
they got, every TRANSFORM "pbn_tip" and POLYDATA "pbn_needle" against the log's shape of the same
time stamp (the tip to 1e-6 mm of the float32 the protocol carries) and the library's CRC-64 of
every message; pbn-igtl's counters must show nothing refused. Both use a registration (90 deg
about z and a shift), so that RAS is not the start frame.

  igtl_e2e.py BUILD_DIR SOURCE_DIR PORT_BASE [OUT_DIR]"""
import json
import os
import signal
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import bench_e2e  # noqa: E402  (the config writer and the two bench processes)


def main():
    build, src, base = os.path.abspath(sys.argv[1]), os.path.abspath(sys.argv[2]), int(sys.argv[3])
    out = sys.argv[4] if len(sys.argv) > 4 else os.path.join(build, "e2e", "igtl")
    os.makedirs(out, exist_ok=True)
    cfg = bench_e2e.write_config(src, out, base)
    log = os.path.join(out, "run.lcmlog")
    fails = []
    live = start(build, out, "live", base + 8, "udpm://239.255.76.67:%d?ttl=0" % (base + 3), log, fails)
    ctl_rc, vb_rc, c, _, wall = bench_e2e.launch(build, cfg, out, ["--stop-depth-mm", "25"], [])
    if ctl_rc != 0 or vb_rc != 0:
        fails.append("the bench run ended %d / %d" % (ctl_rc, vb_rc))
    lp, lm = finish(live, 1, fails)
    replay = start(build, out, "replay", base + 6, "udpm://239.255.76.67:%d?ttl=0" % (base + 7), log, fails)
    time.sleep(1.0)
    t0 = time.time()
    subprocess.run(["lcm-logplayer", "-s", "4", "-l", replay["url"], log], check=True, stdout=subprocess.DEVNULL)
    replay_s = time.time() - t0
    rp, rm = finish(replay, 1, fails)
    print("igtl: bench run %.1f s to %.1f mm. Live: %d TRANSFORM and %d POLYDATA pbn_needle of %d shapes, latency median %.2f ms, "
          "p99 %.2f ms, max %.2f ms. Replay (%.1f s): %d TRANSFORM, path %d points, worst tip %.1e mm, worst length %.1e mm, "
          "target round trip %s; %s" % (
              wall, c.get("depth_mm", 0.0), lp.get("transforms", 0), lp.get("needles", 0), lp.get("log_shapes", 0),
              lp.get("latency_median_ms", -1), lp.get("latency_p99_ms", -1), lp.get("latency_max_ms", -1), replay_s,
              rp.get("transforms", 0), rp.get("path_points", 0), rp.get("worst_pose_mm", -1), rp.get("worst_length_mm", -1),
              rp.get("target_round_trip"), "; ".join(fails) or "ok"))
    return 1 if fails else 0


def start(build, out, name, port, url, log, fails):
    """pbn-igtl NAME on PORT and URL (the registration of the module's docstring) and a probe."""
    d = os.path.join(out, name)
    os.makedirs(d, exist_ok=True)
    cfg = os.path.join(d, "igtl.toml")
    with open(cfg, "w") as f:
        f.write('[igtl]\nport = %d\nlcm_url = "%s"\nregistration = [0, -1, 0, 10,  1, 0, 0, -20,  0, 0, 1, 30,  0, 0, 0, 1]\n'
                % (port, url))
    server = subprocess.Popen([os.path.join(build, "apps", "pbn-igtl"), "--config", cfg, "--out", d], stdout=subprocess.PIPE,
                              stderr=open(os.path.join(d, "igtl.err"), "w"), text=True)
    line = server.stdout.readline()
    if "OpenIGTLink on TCP port %d" % port not in line:
        fails.append("pbn-igtl (%s) did not start: %s %s" % (name, line, open(os.path.join(d, "igtl.err")).read()))
    probe = subprocess.Popen([os.path.join(build, "test", "igtl_probe"), str(port), log, cfg, os.path.join(d, "probe.json")]
                             + (["live"] if name == "live" else []),
                             stdout=subprocess.DEVNULL, stderr=open(os.path.join(d, "probe.err"), "w"))
    time.sleep(0.5)
    return {"name": name, "dir": d, "server": server, "probe": probe, "url": url}


def finish(s, targets, fails):
    """Waits for the probe, stops pbn-igtl; their findings, checked."""
    probe_rc = s["probe"].wait(timeout=120)
    s["server"].send_signal(signal.SIGTERM)
    s["server"].wait(timeout=10)
    pj = os.path.join(s["dir"], "probe.json")
    p = json.load(open(pj)) if os.path.exists(pj) else {"fails": ["the probe wrote nothing"]}
    m = json.load(open(os.path.join(s["dir"], "igtl_metrics.json")))
    fails += ["%s: %s" % (s["name"], f) for f in p["fails"]]
    if probe_rc != 0 and not p["fails"]:
        fails.append("%s: igtl_probe exit %d: %s" % (s["name"], probe_rc, open(os.path.join(s["dir"], "probe.err")).read()[-400:]))
    expected = targets if s["name"] == "replay" else 0
    refused = m["refused_crc"] + m["refused_size"] + m["refused_type"] + m["refused_device"]
    if refused or m["targets_received"] != expected or m["targets_published"] != expected or m["clients_dropped_slow"]:
        fails.append("%s: pbn-igtl counted %d refused, %d targets received, %d published, %d slow clients dropped" % (
            s["name"], refused, m["targets_received"], m["targets_published"], m["clients_dropped_slow"]))
    return p, m


if __name__ == "__main__":
    sys.exit(main())
