#!/usr/bin/python3
"""Plots of one pbn-sim run, after the paper's figures.

usage: scripts/plot_run.py DIR     (DIR holds trajectory.csv, and reference.csv for path runs)

Writes DIR/fig7_paths.png (reference and followed paths, 3-D), DIR/fig8_error.png (error against
insertion depth), DIR/fig16_curvature.png (desired and estimated curvature pairs) and
DIR/fig14_segments.png (segment insertion lengths over time).
"""
import csv
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def read(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        sys.exit(f"plot_run: {path} has no rows")
    return rows


def col(rows, name):
    return [float(r[name]) if r[name] != "" else float("nan") for r in rows]


def main():
    if len(sys.argv) != 2 or sys.argv[1] in ("-h", "--help"):
        print(__doc__.strip())
        return 0 if len(sys.argv) == 2 else 2
    d = sys.argv[1]
    traj_file = os.path.join(d, "trajectory.csv")
    if not os.path.exists(traj_file):
        sys.exit(f"plot_run: {traj_file} not found (run pbn-sim run SCENARIO --out {d} first)")
    rows = read(traj_file)
    ref_file = os.path.join(d, "reference.csv")
    ref = read(ref_file) if os.path.exists(ref_file) else None
    t, depth = col(rows, "t_s"), col(rows, "depth_mm")

    fig = plt.figure(figsize=(6, 6))
    ax = fig.add_subplot(projection="3d")
    if ref:
        ax.plot(col(ref, "x_mm"), col(ref, "y_mm"), col(ref, "z_mm"), "k--", label="reference path")
    ax.plot(col(rows, "tip_x_mm"), col(rows, "tip_y_mm"), col(rows, "tip_z_mm"), label="true tip")
    ax.plot(col(rows, "recon_x_mm"), col(rows, "recon_y_mm"), col(rows, "recon_z_mm"), ":", label="reconstructed tip")
    tx = col(rows, "target_x_mm")
    if any(v == v for v in tx):
        ax.plot(tx, col(rows, "target_y_mm"), col(rows, "target_z_mm"), "r-", label="target")
    ax.set_xlabel("x [mm]"), ax.set_ylabel("y [mm]"), ax.set_zlabel("z [mm]")
    ax.legend()
    ax.set_title("Reference and followed paths (Fig. 7)")
    fig.savefig(os.path.join(d, "fig7_paths.png"), dpi=110)

    if ref:
        fig, ax = plt.subplots(figsize=(7, 4))
        ax.plot(depth, col(rows, "e_pos_mm"), label="reconstructed tip")
        ax.plot(depth, col(rows, "e_pos_true_mm"), label="true tip")
        ax.axhline(0.5, color="grey", lw=0.8, ls="--")
        ax.set_xlabel("insertion depth [mm]"), ax.set_ylabel("e_pos [mm]")
        ax.set_title("Absolute position error (Fig. 8)")
        ax.legend()
        fig.tight_layout()
        fig.savefig(os.path.join(d, "fig8_error.png"), dpi=110)

    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for i, ax in enumerate(axes, start=1):
        ax.plot(t, col(rows, f"cd{i}_per_m"), label=f"desired kappa{i}")
        ax.plot(t, col(rows, f"c{i}_meas_per_m"), label=f"estimated kappa{i}")
        ax.set_ylabel(f"kappa{i} [1/m]")
        ax.legend(loc="upper right")
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title("Desired and estimated curvature pairs (Fig. 16)")
    fig.tight_layout()
    fig.savefig(os.path.join(d, "fig16_curvature.png"), dpi=110)

    fig, ax = plt.subplots(figsize=(7, 4))
    for i in range(1, 5):
        ax.plot(t, col(rows, f"l{i}_mm"), label=f"segment {i}")
    ax.set_xlabel("time [s]"), ax.set_ylabel("insertion length [mm]")
    ax.set_title("Segment insertion lengths (Fig. 14)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(d, "fig14_segments.png"), dpi=110)
    written = ["fig7_paths.png"] + (["fig8_error.png"] if ref else []) + ["fig14_segments.png", "fig16_curvature.png"]
    print(f"wrote {d}/" + ", ".join(written))
    return 0


if __name__ == "__main__":
    sys.exit(main())
