#!/usr/bin/python3
"""End-to-end bench scenarios: pbn-virtual-bench and pbn-controller as two processes over real
sockets (CAN-over-UDP, interrogator UDP, LCM multicast on this host), each on its own ports.

  bench_e2e.py BUILD_DIR SOURCE_DIR CASE PORT_BASE [OUT_DIR]

CASE is one of the names in CASES below. Each case states the expected exit codes and, for a
fault, the longest allowed reaction (fault injected on the virtual bench -> fault detected by
the controller) and safe-state time (fault detected -> every drive confirmed stopped), in
physical seconds. Exit 0 when everything holds; the reason otherwise.

Host stalls. Both programs keep physical time at SCALE x wall time, so a 100 ms freeze of this
VM (seen in CI, even of the SCHED_FIFO controller) is 0.5 s of physical time: longer than the
supervision windows, and the controller then faults, correctly. Such a run says nothing about
the software under test. Each program reports its loop's worst wake-up lateness; a run that
failed while either was later than STALL_LIMIT_S of physical time is reported as invalid and run
again, at most ATTEMPTS times in all. A failure without a stall, or one that repeats, fails."""
import json
import os
import re
import signal
import subprocess
import sys
import time

# config/virtual-bench-fast.toml (5x); PBN_E2E_SLOW=1 (the sanitizer stages) uses the real-time
# config/virtual-bench.toml, because a sanitized process stalls longer than the fast windows allow.
SLOW = os.environ.get("PBN_E2E_SLOW") == "1"
SCALE = 1.0 if SLOW else 5.0
# The bench config's [interrogator] for an instrument's TCP stream (the port stays the case's own).
HYPERION = [("[interrogator]\n", '[interrogator]\nprotocol = "hyperion"\nhost = "127.0.0.1"\nrate_hz = 50\n'),
            ("[virtual_bench]\n", "[virtual_bench]\ninterrogator_hz = 200\n")]
ILLUMISENSE = [("[interrogator]\n", '[interrogator]\nprotocol = "illumisense"\nhost = "127.0.0.1"\nrate_hz = 50\naverage = true\n'),
               ("[virtual_bench]\n", "[virtual_bench]\ninterrogator_hz = 100\n")]
# name: (controller args, virtual bench args, expected controller exit, checks)
CASES = {
    # The Table II path to the end, as accurate as the simulator (LADRC: 0.097 / 0.356 mm true).
    "table2": ([], [], 0, {"true_mean_max_mm": 0.2, "true_max_max_mm": 0.5, "replay": True}),
    # The needle's true gain 20 % above and below the model's (the virtual bench's plant; the
    # controller keeps b0): the adaptive feedback and the tracking supervision on the bench.
    "gain-high": ([], [], 0, {"true_mean_max_mm": 0.25, "true_max_max_mm": 0.8, "scenario_edits": [("o_max_mm = 30.0", "o_max_mm = 30.0\nb = 1.2")]}),
    "gain-low": ([], [], 0, {"true_mean_max_mm": 0.25, "true_max_max_mm": 0.8, "scenario_edits": [("o_max_mm = 30.0", "o_max_mm = 30.0\nb = 0.8")]}),
    # 20 % datagram loss, 10 % corrupted, 5 % reordered and duplicated: no fault, still accurate.
    "datagram-loss": (["--stop-depth-mm", "50"], ["--loss", "0.2", "--malformed", "0.1", "--reorder", "0.05", "--duplicate", "0.05"], 0,
                      {"true_mean_max_mm": 0.3, "invalid_min": 1, "lost_min": 1, "stale_min": 1}),
    # Only malformed datagrams for 0.5 s: counted and dropped, the controller holds, then resumes.
    "malformed-burst": (["--stop-depth-mm", "30"], ["--fault", "malformed:1.0@t=30", "--fault", "malformed:0.0@t=30.5"], 0,
                        {"holds_min": 1, "invalid_min": 20}),
    "interrogator-gap": (["--stop-depth-mm", "30"], ["--fault", "interrogator-silence:0.5@depth=15"], 0, {"holds_min": 1}),
    # The instruments' own TCP streams (docs/interrogator-protocols.md), served by the virtual
    # bench as the instrument would: Table II to the end as accurate as the datagram. Hyperion at
    # 200 Hz brought to 50 Hz (the newest), with one peak in twenty samples NaN and dropped alone;
    # ILLumiSense at 100 Hz averaged to 50 Hz.
    "hyperion": ([], ["--fault", "bad-peak:0.05@t=0"], 0, {"true_mean_max_mm": 0.2, "true_max_max_mm": 0.5, "replay": True,
                                                          "config_edits": HYPERION, "dropped_peaks_min": 100, "invalid_max": 0}),
    "illumisense": ([], [], 0, {"true_mean_max_mm": 0.2, "true_max_max_mm": 0.5, "config_edits": ILLUMISENSE, "combined_min": 1000}),
    # The connection cut and the instrument away for 0.5 s: the controller holds, reconnects, resumes.
    "hyperion-drop": (["--stop-depth-mm", "30"], ["--fault", "connection-drop:0.5@depth=15"], 0,
                      {"holds_min": 1, "config_edits": HYPERION, "disconnects_min": 1, "connects_min": 2}),
    # Only malformed records for 0.5 s: each refused alone (framing intact), a hold, then on.
    "illumisense-malformed": (["--stop-depth-mm", "30"], ["--fault", "malformed:1.0@t=30", "--fault", "malformed:0.0@t=30.5"], 0,
                              {"holds_min": 1, "invalid_min": 20, "config_edits": ILLUMISENSE, "disconnects_max": 0}),
    # The stream falls silent with the connection open: reconnected after the timeout, and the
    # run faults when nothing comes for interrogator.silence_fault_s, as with the datagram.
    "hyperion-silence": (["--stop-depth-mm", "60"], ["--fault", "interrogator-silence@depth=25"], 3,
                         {"reaction_max_s": 1.1, "safe_max_s": 0.3, "faulted_max": 0, "config_edits": HYPERION, "timeouts_min": 1}),
    # A drive fault mid-insertion with operator.after_fault = "wait": the safe state, then the
    # console's "reset" (node 2's fault cleared, every drive enabled where it stopped) and
    # "resume": the insertion goes on from where the needle is to the end, as accurate as table2.
    "drive-fault-reset": (["--stop-depth-mm", "60"], ["--fault", "drive-fault:2@depth=25"], 0,
                          {"config_edits": [("[safety]\n", '[operator]\nafter_fault = "wait"\n\n[safety]\n')], "true_mean_max_mm": 0.2,
                           "true_max_max_mm": 0.5, "recoveries_min": 1, "replay": True,
                           "console": [("awaiting-operator", "reset"), ("reset-done", "resume")]}),
    # operator.after_done = "wait": Table II to the end, the console's "retract" (every segment
    # back together, then home; a new tare), the second run (--auto-start) to the end as
    # accurate as the first, then "stop": the drives released, never restarted between the runs.
    "retract-rerun": ([], [], 0, {"config_edits": [("[safety]\n", '[operator]\nafter_done = "wait"\n\n[safety]\n')], "insertions": 2,
                                  "true_mean_max_mm": 0.2, "true_max_max_mm": 0.5, "runs_min": 2, "retracts_min": 1, "replay": True,
                                  "console": [("awaiting-operator", "retract"), ("awaiting-operator", "stop")]}),
    # Section VI.C on the bench (scenarios/target-hitting.toml): the virtual bench publishes its
    # moving target on PBN_TARGET at 20 Hz, the controller aims at the predicted intercept; the
    # true tip ends within true_target_max_mm of where the target truly is, and replay predicts
    # every aim again from the logged readings.
    "moving-target": ([], [], 0, {"config_edits": [('scenario = "../scenarios/paper-ladrc.toml"', 'scenario = "../scenarios/target-hitting.toml"')],
                                  "true_target_max_mm": 0.5, "targets_min": 1000, "replay": True}),
    # Faults mid-insertion: the safe state within the stated time.
    "drive-fault": (["--stop-depth-mm", "60"], ["--fault", "drive-fault:2@depth=25"], 3, {"reaction_max_s": 0.05, "safe_max_s": 0.3,
                                                                                          "faulted_max": 1}),
    "heartbeat-loss": (["--stop-depth-mm", "60"], ["--fault", "heartbeat-loss:3@depth=25"], 4, {"reaction_max_s": 0.35, "safe_max_s": 1.2}),
    "interrogator-silence": (["--stop-depth-mm", "60"], ["--fault", "interrogator-silence@depth=25"], 3, {"reaction_max_s": 1.1, "safe_max_s": 0.3,
                                                                                                          "faulted_max": 0}),
    "bus-off": (["--stop-depth-mm", "60"], ["--fault", "bus-off:0.3@depth=25"], 3, {"reaction_max_s": 0.05, "safe_max_s": 0.6}),
    # The controller's host freezes (SIGSTOP) for 0.75 s of physical time at 25 s, with the drives
    # enabled: the drives' consumer of the master's heartbeat (0.5 s) stops them on their own, and
    # the controller, when it runs again, takes the EMCY, faults and confirms the safe state. (At
    # 1 s the virtual bench takes the controller for gone and ends: 0.75 s sits between the two.)
    # The stall is the test here: only a stall of the virtual bench makes a run invalid.
    "controller-freeze": (["--stop-depth-mm", "60"], [], 3, {"freeze_at_s": 25.0, "freeze_s": 0.75, "fault_re": "EMCY 0x8130",
                                                             "safe_max_s": 1.0}),
}


def rss_kb(pid):
    """A process's resident set [kB] (VmRSS), or None once it is gone."""
    try:
        for line in open("/proc/%d/status" % pid):
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        return None
    return None


def write_config(src, out, base, template=None, edits=(), scenario_edits=()):
    """OUT/bench.toml: config/TEMPLATE (by default the fast or, with PBN_E2E_SLOW, the real-time
    virtual bench) on the ports from BASE, with the (old, new) text EDITS; with SCENARIO_EDITS, its
    scenario is copied to OUT/scenario.toml with those edits and used instead."""
    template = template or ("virtual-bench.toml" if SLOW else "virtual-bench-fast.toml")
    text = open(os.path.join(src, "config", template)).read()
    for old, new in edits:
        if old not in text:
            raise ValueError("config/%s has no '%s' to edit" % (template, old))
        text = text.replace(old, new, 1)
    if scenario_edits:
        name = re.search(r'scenario = "\.\./scenarios/([^"]+)"', text).group(1)
        scen = open(os.path.join(src, "scenarios", name)).read()
        for old, new in scenario_edits:
            if old not in scen:
                raise ValueError("scenarios/%s has no '%s' to edit" % (name, old))
            scen = scen.replace(old, new, 1)
        open(os.path.join(out, "scenario.toml"), "w").write(scen)
        text = text.replace('scenario = "../scenarios/%s"' % name, 'scenario = "%s"' % os.path.join(out, "scenario.toml"))
    text = text.replace('scenario = "../scenarios/', 'scenario = "%s/scenarios/' % src)
    text = text.replace("udp:47001:127.0.0.1:47002", "udp:%d:127.0.0.1:%d" % (base, base + 1))
    text = text.replace("udp:47002:127.0.0.1:47001", "udp:%d:127.0.0.1:%d" % (base + 1, base))
    text = text.replace("port = 47010", "port = %d" % (base + 2))
    text = text.replace('"127.0.0.1:47010"', '"127.0.0.1:%d"' % (base + 2))
    text = text.replace("udpm://239.255.76.67:7667", "udpm://239.255.76.67:%d" % (base + 3))
    path = os.path.join(out, "bench.toml")
    open(path, "w").write(text)
    return path


# The tightest limit the cases check (a drive fault's reaction, 0.05 s); a wake-up later than this
# in physical time can fail a run on its own.
STALL_LIMIT_S = 0.05
ATTEMPTS = 3


def host_stall_s(c, v, controller_counts=True):
    """The worst stall, in physical seconds, and what stalled: the two loops' latest wake-up and
    the controller's worst interrogator sample delivery (sample_max_delay_ms, physical already: its
    stream thread, off the loop, can be held up while both loops keep time). Only the virtual
    bench's counts when not controller_counts: a case that stalls the controller."""
    wall = lambda ms: ms * 1e-3 * SCALE  # noqa: E731
    worst = [(wall(v.get("loop_max_late_ms", 0.0)), "pbn-virtual-bench woke %.1f ms late" % v.get("loop_max_late_ms", 0.0))]
    if controller_counts:
        worst += [(wall(c.get("loop_max_late_ms", 0.0)), "pbn-controller woke %.1f ms late" % c.get("loop_max_late_ms", 0.0)),
                  (c.get("sample_max_delay_ms", 0.0) * 1e-3, "an interrogator sample reached pbn-controller's loop %.1f ms late" %
                   (c.get("sample_max_delay_ms", 0.0) / SCALE))]
    return max(worst)


def with_stall_retries(name, attempt, controller_counts=True):
    """Runs attempt() -> (ok, controller metrics, virtual bench metrics) until it passes, fails
    without a host stall, or ATTEMPTS runs are used. Returns whether the last one passed."""
    for k in range(1, ATTEMPTS + 1):
        ok, c, v = attempt()
        if ok:
            return True
        stall, who = host_stall_s(c or {}, v or {}, controller_counts)
        if stall <= STALL_LIMIT_S or k == ATTEMPTS:
            return False
        print("%s: attempt %d invalid: %s (%.3f s physical at %gx, limit %.3f s); running it again" % (
            name, k, who, stall, SCALE, STALL_LIMIT_S), flush=True)
    return False


def console_watch(err_path, script):
    """A WATCH for launch(): the operator at the console. SCRIPT is a list of (regex, command): once
    the controller's stderr (its events) has a line matching the regex, the command goes to its
    stdin, in order."""
    def watch(ctl, t0):
        seen = 0
        for pattern, command in script:
            while True:
                lines = open(err_path).read().splitlines()
                hit = next((i for i in range(seen, len(lines)) if re.search(pattern, lines[i])), None)
                if hit is not None:
                    seen = hit + 1
                    ctl.stdin.write(command + "\n")
                    ctl.stdin.flush()
                    break
                if ctl.poll() is not None or time.time() - t0 > 600:
                    return
                time.sleep(0.02)
    return watch


def launch(build, cfg, out, cargs, vargs, freeze_at_s=None, freeze_s=0.0, watch=None):
    """Runs pbn-virtual-bench and pbn-controller (--auto-start, its LCM log in OUT/run.lcmlog) on
    config CFG to the end; with FREEZE_AT_S, stops the controller's process (SIGSTOP) at that
    physical time for FREEZE_S; WATCH(controller Popen, wall start) runs while it does (the
    controller's stdin is then a pipe). Returns (controller exit, virtual bench exit, controller
    metrics, virtual bench metrics, wall seconds)."""
    for f in ("controller_metrics.json", "virtual_bench_metrics.json"):  # never read an earlier attempt's
        if os.path.exists(os.path.join(out, f)):
            os.remove(os.path.join(out, f))
    apps = os.path.join(build, "apps")
    vb = subprocess.Popen([os.path.join(apps, "pbn-virtual-bench"), "--config", cfg, "--out", out, "--quiet"] + vargs,
                          stdout=subprocess.DEVNULL, stderr=open(os.path.join(out, "vb.err"), "w"))
    time.sleep(0.1)
    t0 = time.time()
    ctl = subprocess.Popen([os.path.join(apps, "pbn-controller"), "--config", cfg, "--auto-start", "--log", os.path.join(out, "run.lcmlog"),
                            "--out", out] + cargs, stdin=subprocess.PIPE if watch else subprocess.DEVNULL,
                           stdout=subprocess.DEVNULL, text=True,
                           stderr=open(os.path.join(out, "ctl.err"), "w"))
    if freeze_at_s is not None:
        time.sleep(freeze_at_s / SCALE)
        ctl.send_signal(signal.SIGSTOP)
        time.sleep(freeze_s / SCALE)
        ctl.send_signal(signal.SIGCONT)
    if watch is not None:
        watch(ctl, t0)
    ctl_rc = ctl.wait(timeout=900)
    vb_rc = vb.wait(timeout=120)
    wall = time.time() - t0
    metrics = []
    for name, rc, f, err in (("pbn-controller", ctl_rc, "controller_metrics.json", "ctl.err"),
                             ("pbn-virtual-bench", vb_rc, "virtual_bench_metrics.json", "vb.err")):
        if not os.path.exists(os.path.join(out, f)):
            raise RuntimeError("%s (exit %d) wrote no %s; its stderr ends: %s" % (name, rc, f, open(os.path.join(out, err)).read()[-600:]))
        metrics.append(json.load(open(os.path.join(out, f))))
    return ctl_rc, vb_rc, metrics[0], metrics[1], wall


def main():
    build, src, case, base = os.path.abspath(sys.argv[1]), os.path.abspath(sys.argv[2]), sys.argv[3], int(sys.argv[4])
    out = sys.argv[5] if len(sys.argv) > 5 else os.path.join(build, "e2e", case)
    os.makedirs(out, exist_ok=True)

    def attempt():
        rc, c, v = run_case(build, src, case, base, out)
        return rc == 0, c, v

    # A case that freezes the controller makes its stall the test: only the virtual bench's (the
    # hardware's, which never stalls on a real bench) makes such a run invalid.
    return 0 if with_stall_retries(case, attempt, controller_counts="freeze_at_s" not in CASES[case][3]) else 1


def run_case(build, src, case, base, out):
    """One run of CASE: (0 or 1, controller metrics, virtual bench metrics); prints its summary."""
    cargs, vargs, want_rc, checks = CASES[case]
    cfg = write_config(src, out, base, edits=checks.get("config_edits", ()), scenario_edits=checks.get("scenario_edits", ()))
    watch = console_watch(os.path.join(out, "ctl.err"), checks["console"]) if "console" in checks else None
    ctl_rc, vb_rc, c, v, wall = launch(build, cfg, out, cargs, vargs, checks.get("freeze_at_s"), checks.get("freeze_s", 0.0), watch)
    fails = []
    if ctl_rc != want_rc:
        fails.append("controller exit %d, expected %d (%s)" % (ctl_rc, want_rc, open(os.path.join(out, "ctl.err")).read()[-600:]))
    if vb_rc != 0:
        fails.append("virtual bench exit %d: a drive was still moving at the end" % vb_rc)
    if not v["drives_stopped"]:
        fails.append("drives still moving: %s" % v["drive_states"])
    if v["permissibility_violation"]:
        ev = os.path.join(out, "virtual_bench_events.txt")
        first = [l.strip() for l in open(ev) if "permissibility broken" in l] if os.path.exists(ev) else []
        fails.append("the real (lagging) segment positions broke P1-P2 by more than %.3f mm + speed x %.4f s (%s)" %
                     (v["permissibility_tolerance_mm"], v["permissibility_lag_skew_s"], first[0] if first else "no event logged"))
    if v["following_error_faults"]:
        fails.append("%d following-error faults" % v["following_error_faults"])
    # The end releases the drives (disabled, heartbeat consumer off, pre-operational): none faults
    # when the controller's heartbeat stops, except a drive whose own fault ended the run
    # (faulted_max; a bus-off or a frozen controller faults them all through their consumer).
    if want_rc == 0 and (v["drives_faulted"] or any(s.strip() != "switch on disabled" for s in v["drive_states"].split(","))):
        fails.append("after the end the drives are %s, expected switch on disabled" % v["drive_states"])
    if "faulted_max" in checks and v["drives_faulted"] > checks["faulted_max"]:
        fails.append("%d drives faulted after the end (%s), at most %d may" % (v["drives_faulted"], v["drive_states"], checks["faulted_max"]))
    if "true_mean_max_mm" in checks and not v["true_mean_mm"] <= checks["true_mean_max_mm"]:
        fails.append("true mean error %.3f mm > %.3f" % (v["true_mean_mm"], checks["true_mean_max_mm"]))
    if "true_max_max_mm" in checks and not v["true_max_mm"] <= checks["true_max_max_mm"]:
        fails.append("true max error %.3f mm > %.3f" % (v["true_max_mm"], checks["true_max_max_mm"]))
    if "true_target_max_mm" in checks and not v["true_target_mm"] <= checks["true_target_max_mm"]:
        fails.append("the true tip ended %.3f mm from the target, more than %.3f" % (v["true_target_mm"], checks["true_target_max_mm"]))
    if "targets_min" in checks and not c.get("targets", {}).get("accepted", 0) >= checks["targets_min"]:
        fails.append("%s target readings accepted, expected at least %d" % (c.get("targets", {}).get("accepted"), checks["targets_min"]))
    d = c["datagrams"]
    for field in ("invalid", "lost", "stale", "dropped_peaks", "combined", "connects", "disconnects", "timeouts"):
        if field + "_min" in checks and d[field] < checks[field + "_min"]:
            fails.append("datagrams %s = %d, expected at least %d" % (field, d[field], checks[field + "_min"]))
        if field + "_max" in checks and d[field] > checks[field + "_max"]:
            fails.append("datagrams %s = %d, expected at most %d" % (field, d[field], checks[field + "_max"]))
    if "fault_re" in checks and not re.search(checks["fault_re"], c["fault"]):
        fails.append("fault '%s', expected one matching '%s'" % (c["fault"], checks["fault_re"]))
    for field in ("recoveries", "runs", "retracts"):
        if field + "_min" in checks and c[field] < checks[field + "_min"]:
            fails.append("%s = %d, expected at least %d" % (field, c[field], checks[field + "_min"]))
    if "insertions" in checks:  # each insertion's truth, as accurate as a single run's
        ins = v["insertions"]
        if len(ins) != checks["insertions"]:
            fails.append("%d insertions in the truth, expected %d" % (len(ins), checks["insertions"]))
        for k, i in enumerate(ins):
            if not (i["true_mean_mm"] <= checks["true_mean_max_mm"] and i["true_max_mm"] <= checks["true_max_max_mm"]):
                fails.append("insertion %d: true mean %.3f mm, max %.3f mm" % (k + 1, i["true_mean_mm"], i["true_max_mm"]))
        print("insertions: " + "; ".join("%d: true mean %.3f mm, max %.3f mm, to %.1f mm, final %.3f mm" % (
            k + 1, i["true_mean_mm"], i["true_max_mm"], i["depth_mm"], i["true_final_mm"]) for k, i in enumerate(ins)))
    if "holds_min" in checks and c["holds"] < checks["holds_min"]:
        fails.append("holds = %d, expected at least %d" % (c["holds"], checks["holds_min"]))
    reaction = safe = None
    if "reaction_max_s" in checks:
        # Both processes count physical time from their own start; align them on the wall clock.
        inject_wall = v["epoch_unix_s"] + v["first_fault_t_s"] / SCALE
        detect_wall = c["epoch_unix_s"] + c["fault_t_s"] / SCALE
        reaction = (detect_wall - inject_wall) * SCALE
        if v["first_fault_t_s"] < 0 or c["fault_t_s"] < 0:
            fails.append("the fault was not injected or not detected")
        elif not reaction <= checks["reaction_max_s"]:
            fails.append("reaction %.3f s > %.3f s" % (reaction, checks["reaction_max_s"]))
    if "safe_max_s" in checks:
        safe = (c["safe_t_s"] - c["fault_t_s"]) if c["safe_t_s"] >= 0 and c["fault_t_s"] >= 0 else None
        if want_rc == 3 and (safe is None or safe > checks["safe_max_s"]):
            fails.append("safe state after %s s, limit %.2f s" % (safe, checks["safe_max_s"]))
    if checks.get("replay"):
        r = subprocess.run([os.path.join(build, "apps", "pbn-controller"), "--config", cfg, "--replay", os.path.join(out, "run.lcmlog")],
                           capture_output=True, text=True)
        print(r.stdout.strip())
        if r.returncode != 0:
            fails.append("replay did not reproduce the decisions")
    if v.get("mode") == "target":  # no path: the tip's distance to the target at the end
        accuracy = "the true tip %.3f mm from the target (reconstructed %.3f mm), target at (%s) mm, %d readings" % (
            v["true_target_mm"], c["target_mm"], ", ".join("%.2f" % x for x in v["target_final_mm"]), c["targets"]["accepted"])
    else:
        accuracy = "true mean %.3f mm, max %.3f mm" % (v["true_mean_mm"], v["true_max_mm"])
    print("%s: controller exit %d (%s), %s, depth %.1f mm, %.1f s physical in %.1f s wall%s%s, "
          "latest wake-up %.1f ms (controller) %.1f ms (virtual bench); %s" % (
              case, ctl_rc, c["state"], accuracy, v["depth_mm"], c["duration_s"], wall,
              "" if reaction is None else ", reaction %.3f s" % reaction, "" if safe is None else ", safe after %.3f s" % safe,
              c["loop_max_late_ms"], v["loop_max_late_ms"], c["fault"] or "no fault"))
    for f in fails:
        print("FAIL: " + f)
    return (1 if fails else 0), c, v


if __name__ == "__main__":
    sys.exit(main())
