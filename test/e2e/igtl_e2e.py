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

Beside the replay's probe, two clients that share no code with the library or with pbn-igtl:
scripts/igtl_client.py, written from the protocol specification, must decode every message
(its own CRC-64 and body layouts) to the same tips (every float32 equal), needles and path as the
probe, and its TRANSFORM "pbn_target" must come back as a POINT; scripts/live_view.py (off
screen) must draw the run and save its figure.

  igtl_e2e.py BUILD_DIR SOURCE_DIR PORT_BASE [OUT_DIR]"""
import json
import os
import signal
import struct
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
    spec, view = start_independent(src, replay)
    time.sleep(1.0)
    t0 = time.time()
    subprocess.run(["lcm-logplayer", "-s", "4", "-l", replay["url"], log], check=True, stdout=subprocess.DEVNULL)
    replay_s = time.time() - t0
    rp, rm = finish(replay, 2, fails)
    spec_line = check_independent(replay, spec, view, rp, rm, fails)
    print("igtl: bench run %.1f s to %.1f mm. Live: %d TRANSFORM and %d POLYDATA pbn_needle of %d shapes, latency median %.2f ms, "
          "p99 %.2f ms, max %.2f ms. Replay (%.1f s): %d TRANSFORM, path %d points, worst tip %.1e mm, worst length %.1e mm, "
          "target round trip %s; %s" % (
              wall, c.get("depth_mm", 0.0), lp.get("transforms", 0), lp.get("needles", 0), lp.get("log_shapes", 0),
              lp.get("latency_median_ms", -1), lp.get("latency_p99_ms", -1), lp.get("latency_max_ms", -1), replay_s,
              rp.get("transforms", 0), rp.get("path_points", 0), rp.get("worst_pose_mm", -1), rp.get("worst_length_mm", -1),
              rp.get("target_round_trip"), "; ".join(fails) or "ok"))
    print("igtl: " + spec_line)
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
    return {"name": name, "dir": d, "server": server, "probe": probe, "url": url, "port": port}


SPEC_TARGET = (-3.5, 22.0, 71.25)  # RAS [mm], sent by the specification's client as a TRANSFORM


def start_independent(src, replay):
    """The client written from the specification and the live view, on the replay's server."""
    d, port = replay["dir"], replay["port"]
    spec = subprocess.Popen([sys.executable, os.path.join(src, "scripts", "igtl_client.py"), "--port", str(port), "--idle-s", "3",
                             "--dump", os.path.join(d, "spec.jsonl"), "--send-target"] + [str(x) for x in SPEC_TARGET],
                            stdout=subprocess.DEVNULL, stderr=open(os.path.join(d, "spec.err"), "w"))
    env = dict(os.environ, MPLBACKEND="Agg")
    view = subprocess.Popen([sys.executable, os.path.join(src, "scripts", "live_view.py"), "--port", str(port), "--idle-exit", "3",
                             "--save", os.path.join(d, "live_view.png"), "--summary", os.path.join(d, "live_view.json")],
                            stdout=subprocess.DEVNULL, stderr=open(os.path.join(d, "live_view.err"), "w"), env=env)
    return spec, view


def check_independent(replay, spec, view, probe, metrics, fails):
    """What the specification's client decoded, against the library's probe; the live view's summary."""
    d = replay["dir"]
    spec_rc, view_rc = spec.wait(timeout=120), view.wait(timeout=120)
    if spec_rc != 0:
        fails.append("igtl_client.py exit %d: %s" % (spec_rc, open(os.path.join(d, "spec.err")).read()[-400:]))
    msgs = [json.loads(x) for x in open(os.path.join(d, "spec.jsonl"))] if os.path.exists(os.path.join(d, "spec.jsonl")) else []
    f32 = lambda x: struct.unpack(">f", struct.pack(">f", x))[0]  # noqa: E731
    tips = [m for m in msgs if m["type"] == "TRANSFORM" and m["device"] == "pbn_tip"]
    needles = [m for m in msgs if m["type"] == "POLYDATA" and m["device"] == "pbn_needle"]
    paths = [m for m in msgs if m["type"] == "POLYDATA" and m["device"] == "pbn_path"]
    loops = [m for m in msgs if m["type"] == "STRING" and m["device"] == "pbn_loop"]
    ptips = probe.get("tips", [])
    if len(tips) != len(ptips) or len(tips) < 20:
        fails.append("the specification's client decoded %d tips, the library's %d" % (len(tips), len(ptips)))
    differ = 0
    for s, p in zip(tips, ptips):
        mine = [f32(x) for row in s["matrix"][:3] for x in row]
        theirs = [f32(x) for x in p[1:]]
        ns = (s["timestamp"] >> 32) * 1e9 + (s["timestamp"] & 0xFFFFFFFF) * 1e9 / 2.0 ** 32
        if mine != theirs or abs(ns / 1e3 - p[0]) > 1.0:
            differ += 1
    if differ:
        fails.append("%d tips decoded by the specification's client differ from the library's" % differ)
    if [len(m["points"]) for m in needles] != probe.get("needle_points", []):
        fails.append("the needles' point counts differ between the two decoders")
    if any(len(m["lines"]) != 1 or m["lines"][0] != list(range(len(m["points"]))) for m in needles + paths):
        fails.append("a POLYDATA is not one line cell through its points in order")
    if not paths or len(paths[0]["points"]) != probe.get("path_points"):
        fails.append("the path: %s points decoded, the library's %d" % (len(paths[0]["points"]) if paths else "no", probe.get("path_points", 0)))
    if len(loops) != len(tips) or any("depth_mm" not in json.loads(m["text"]) for m in loops):
        fails.append("%d STRING pbn_loop for %d tips, or one without depth_mm" % (len(loops), len(tips)))
    back = [m for m in msgs if m["type"] == "POINT" and m["device"] == "pbn_target"
            and max(abs(a - b) for a, b in zip(m["points"][0]["position"], SPEC_TARGET)) < 1e-3]
    if not back:
        fails.append("the TRANSFORM pbn_target of the specification's client did not come back as a POINT")
    v = json.load(open(os.path.join(d, "live_view.json"))) if os.path.exists(os.path.join(d, "live_view.json")) else {}
    if view_rc != 0 or v.get("loop_samples", 0) != len(tips) or v.get("path_points", 0) < 100 or \
            not os.path.exists(os.path.join(d, "live_view.png")):
        fails.append("live_view.py exit %d, %s loop samples, %s path points: %s" % (
            view_rc, v.get("loop_samples"), v.get("path_points"), open(os.path.join(d, "live_view.err")).read()[-400:]))
    if metrics.get("strings_sent") != metrics.get("transforms_sent"):
        fails.append("pbn-igtl sent %s STRING pbn_loop for %s TRANSFORM" % (metrics.get("strings_sent"), metrics.get("transforms_sent")))
    types = sorted({"%s %s" % (m["type"], m["device"]) for m in msgs})
    return ("the specification's client decoded %d messages (%s), %d tips equal to the library's, its target back: %s; "
            "live view: %s loop samples to %s mm" % (len(msgs), ", ".join(types), len(tips) - differ, bool(back),
                                                    v.get("loop_samples"), v.get("last_depth_mm")))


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
