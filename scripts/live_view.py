#!/usr/bin/python3
"""The bench, live, without 3D Slicer: the reference path, the reconstructed needle and its tip,
the reconstructed tip error against depth, and the low-level loop's curvature pairs (the desired
c^d of eq. (7) beside the feedback c it was closed on), redrawn while pbn-controller runs.

Debian has no Python bindings of LCM, so it reads pbn-igtl (docs/slicer.md) over OpenIGTLink with
scripts/igtl_client.py: POLYDATA "pbn_path" and "pbn_needle", TRANSFORM "pbn_tip", POINT
"pbn_target", STATUS "pbn_state" and STRING "pbn_loop". Positions are pbn-igtl's, in RAS [mm]
through its registration.

  scripts/live_view.py [--host H] [--port N] [--save PNG] [--idle-exit S] [--summary JSON]
--save writes the figure when the view ends; --idle-exit ends it once S seconds pass without a
message (after the first); closing the window ends it too. With no display (no $DISPLAY), it
draws off screen: give --save."""
import argparse
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import igtl_client  # noqa: E402

import matplotlib  # noqa: E402

if not os.environ.get("DISPLAY") and "MPLBACKEND" not in os.environ:
    matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


class View:
    def __init__(self):
        self.path = []
        self.needle = []
        self.tip = None
        self.target = None
        self.state = "waiting for pbn-igtl"
        self.depth, self.err = [], []
        self.cd, self.c, self.cdepth = [], [], []
        self.counts = {}
        self.bad = 0
        self.dirty = True

    def take(self, m):
        if isinstance(m, igtl_client.ProtocolError):
            self.bad += 1
            return
        key = "%s %s" % (m["type"], m["device"])
        self.counts[key] = self.counts.get(key, 0) + 1
        self.dirty = True
        if key == "POLYDATA pbn_path":
            self.path = m["points"]
        elif key == "POLYDATA pbn_needle":
            self.needle = m["points"]
        elif key == "TRANSFORM pbn_tip":
            self.tip = [row[3] for row in m["matrix"][:3]]
        elif key == "POINT pbn_target" and m["points"]:
            self.target = m["points"][0]["position"]
        elif key == "STATUS pbn_state":
            self.state = m["message"]
        elif key == "STRING pbn_loop":
            try:
                d = json.loads(m["text"])
            except ValueError:
                self.bad += 1
                return
            if d.get("depth_mm") is None:
                return
            if d.get("e_pos_mm") is not None:
                self.depth.append(d["depth_mm"])
                self.err.append(d["e_pos_mm"])
            if d.get("cd_per_m") and d.get("c_per_m"):
                self.cdepth.append(d["depth_mm"])
                self.cd.append(d["cd_per_m"])
                self.c.append(d["c_per_m"])


def setup():
    fig = plt.figure(figsize=(12, 8), dpi=100)
    ax3 = fig.add_subplot(2, 2, 1, projection="3d")
    axe = fig.add_subplot(2, 2, 2)
    axk1 = fig.add_subplot(2, 2, 3)
    axk2 = fig.add_subplot(2, 2, 4, sharex=axk1)
    return fig, ax3, axe, axk1, axk2


def draw(v, fig, ax3, axe, axk1, axk2):
    ax3.cla()
    if v.path:
        ax3.plot(*zip(*v.path), color="0.55", lw=4.0, alpha=0.5, label="reference path")  # under the needle
    if v.needle:
        ax3.plot(*zip(*v.needle), color="tab:blue", lw=1.5, label="reconstructed needle")
    if v.tip:
        ax3.scatter(*[[x] for x in v.tip], color="tab:red", s=25, label="tip")
    if v.target:
        ax3.scatter(*[[x] for x in v.target], color="tab:orange", marker="*", s=80, label="target")
    pts = v.path + v.needle
    if pts:
        lo = [min(p[i] for p in pts) for i in range(3)]
        hi = [max(p[i] for p in pts) for i in range(3)]
        half = max(max(h - l for l, h in zip(lo, hi)) / 2.0, 1.0)
        for i, setlim in enumerate((ax3.set_xlim, ax3.set_ylim, ax3.set_zlim)):
            mid = (lo[i] + hi[i]) / 2.0
            setlim(mid - half, mid + half)
    ax3.set_xlabel("R [mm]")
    ax3.set_ylabel("A [mm]")
    ax3.set_zlabel("S [mm]")
    if pts:
        ax3.legend(loc="upper left", fontsize=8)
    ax3.set_title("path and reconstructed needle (RAS)")
    axe.cla()
    axe.plot(v.depth, v.err, color="tab:blue", lw=1.0)
    axe.set_xlabel("depth [mm]")
    axe.set_ylabel("tip error [mm]")
    axe.set_title("reconstructed tip error against depth")
    axe.grid(True, alpha=0.3)
    for ax, i in ((axk1, 0), (axk2, 1)):
        ax.cla()
        ax.plot(v.cdepth, [x[i] for x in v.cd], color="tab:orange", lw=3.0, alpha=0.6, label="desired c^d")
        ax.plot(v.cdepth, [x[i] for x in v.c], color="tab:green", lw=1.0, label="feedback c")
        ax.set_xlabel("depth [mm]")
        ax.set_ylabel("curvature %d [1/m]" % (i + 1))
        ax.grid(True, alpha=0.3)
        if v.cd:
            ax.legend(loc="upper right", fontsize=8)
    axk1.set_title("curvature pairs of the low-level loop")
    fig.suptitle("pbn live view: %s" % v.state[:110], fontsize=10)
    fig.tight_layout()


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, default=18944)
    ap.add_argument("--save", help="write the figure here when the view ends")
    ap.add_argument("--idle-exit", type=float, default=0.0, help="end after this many quiet seconds (0: never)")
    ap.add_argument("--summary", help="what was received, as JSON")
    ap.add_argument("--max-s", type=float, default=0.0, help="end after this many seconds (0: never)")
    a = ap.parse_args()
    interactive = matplotlib.get_backend().lower() != "agg"
    if not interactive and not a.save:
        print("live_view: no display: give --save PNG (or set DISPLAY)", file=sys.stderr)
        return 2
    try:
        c = igtl_client.Client(a.host, a.port)
    except OSError as e:
        print("live_view: cannot connect to pbn-igtl at %s:%d: %s" % (a.host, a.port, e), file=sys.stderr)
        return 1
    v = View()
    fig, *axes = setup()
    if interactive:
        plt.ion()
        plt.show(block=False)
    t0 = last = time.time()
    drawn = 0.0
    while not c.closed:
        for m in c.poll(0.05):
            v.take(m)
            last = time.time()
        now = time.time()
        if interactive and not plt.fignum_exists(fig.number):
            break
        if v.dirty and interactive and now - drawn > 0.2:
            draw(v, fig, *axes)
            fig.canvas.draw_idle()
            v.dirty, drawn = False, now
        if interactive:
            fig.canvas.flush_events()
        if a.idle_exit > 0 and v.counts and now - last > a.idle_exit:
            break
        if a.max_s > 0 and now - t0 > a.max_s:
            break
    c.close()
    draw(v, fig, *axes)
    if a.save:
        fig.savefig(a.save)
    if a.summary:
        with open(a.summary, "w") as f:
            json.dump({"counts": v.counts, "refused": v.bad, "path_points": len(v.path), "needle_points": len(v.needle),
                       "loop_samples": len(v.depth), "curvature_samples": len(v.cd), "last_depth_mm": v.depth[-1] if v.depth else None,
                       "state": v.state}, f, indent=1)
    print("live_view: %d messages (%d refused), %d loop samples to %.1f mm; %s" % (
        sum(v.counts.values()), v.bad, len(v.depth), v.depth[-1] if v.depth else 0.0, v.state[:80]))
    return 1 if v.bad else 0


if __name__ == "__main__":
    sys.exit(main())
