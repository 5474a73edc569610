#!/usr/bin/python3
"""Plots of one bench run (pbn-virtual-bench + pbn-controller with --out DIR).

usage: scripts/plot_bench.py DIR

Reads DIR/reference.csv and DIR/truth.csv (the virtual bench: the true tip) and
DIR/controller_shape.csv, DIR/controller_decisions.csv (the controller: the reconstructed tip and
its decisions). Writes DIR/bench_paths.png (3-D, after the paper's Fig. 7), DIR/bench_error.png
(true and reconstructed error against depth, Fig. 8) and DIR/bench_curvature.png (c^d and the
low-level loop's c at every command, Fig. 16).
"""
import csv
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def read(path):
    if not os.path.exists(path):
        sys.exit(f"plot_bench: {path} not found (run the bench with --out)")
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def col(rows, name):
    return [float(r[name]) for r in rows]


def main():
    if len(sys.argv) != 2 or sys.argv[1] in ("-h", "--help"):
        print(__doc__.strip())
        return 0 if len(sys.argv) == 2 else 2
    d = sys.argv[1]
    ref, truth = read(os.path.join(d, "reference.csv")), read(os.path.join(d, "truth.csv"))
    shape, dec = read(os.path.join(d, "controller_shape.csv")), read(os.path.join(d, "controller_decisions.csv"))
    shape = [r for r in shape if r["state"] not in ("connect", "home", "ready")]

    fig = plt.figure(figsize=(6, 6))
    ax = fig.add_subplot(projection="3d")
    ax.plot(col(ref, "x_mm"), col(ref, "y_mm"), col(ref, "z_mm"), "k--", label="reference path")
    ax.plot(col(truth, "tip_x_mm"), col(truth, "tip_y_mm"), col(truth, "tip_z_mm"), label="true tip (virtual bench)")
    ax.plot(col(shape, "recon_x_mm"), col(shape, "recon_y_mm"), col(shape, "recon_z_mm"), ":", label="reconstructed (controller)")
    ax.set_xlabel("x [mm]"), ax.set_ylabel("y [mm]"), ax.set_zlabel("z [mm]")
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title("Bench run: pbn-controller + pbn-virtual-bench")
    fig.tight_layout()
    fig.savefig(os.path.join(d, "bench_paths.png"), dpi=120)

    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(col(truth, "depth_mm"), col(truth, "e_pos_true_mm"), label="true tip")
    ax.plot(col(shape, "depth_mm"), col(shape, "e_pos_mm"), ":", label="reconstructed tip")
    ax.set_xlabel("insertion depth [mm]"), ax.set_ylabel("e_pos [mm]")
    ax.grid(alpha=0.3), ax.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(d, "bench_error.png"), dpi=120)

    cmd = [r for r in dec if r["kind"] == "command"]
    fig, axs = plt.subplots(2, 1, figsize=(7, 4.5), sharex=True)
    for i, a in enumerate(axs):
        a.plot(col(cmd, "t_s"), col(cmd, f"cd{i + 1}_per_m"), "k--", label="c^d")
        a.plot(col(cmd, "t_s"), col(cmd, f"c{i + 1}_per_m"), label="c (model-corrected)")
        a.set_ylabel(f"kappa_{i + 1} [1/m]"), a.grid(alpha=0.3)
    axs[0].legend(fontsize=8)
    axs[1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(os.path.join(d, "bench_curvature.png"), dpi=120)
    print(f"plots: {d}/bench_paths.png, bench_error.png, bench_curvature.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
