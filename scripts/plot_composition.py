#!/usr/bin/python3
"""Pictures of a granular-composition-sweep output folder (the paper's figures 5 and 6).

Usage:  /usr/bin/python3 scripts/plot_composition.py OUTDIR [--dpi 110]

Reads OUTDIR/summary.csv and OUTDIR/<case>/profile_centre.csv and writes
  fig5_profiles.png    vertical profiles of V_x and c at the channel centre, one line per Phi_S,
                       one row per angle
  fig6_mass_flow.png   mass flow rate Q (total, small, large) vs Phi_S, one panel per angle
Needs Debian's python3-matplotlib and python3-numpy (Agg backend).
"""
import argparse
import csv
import os
import sys
import textwrap

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def read_csv(path):
    with open(path) as f:
        lines = [l for l in f]
    comments = [l[1:].strip() for l in lines if l.startswith("#")]
    rows = list(csv.DictReader([l for l in lines if not l.startswith("#")]))
    return comments, rows


def num(r, k):
    try:
        return float(r[k])
    except (KeyError, ValueError):
        return float("nan")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("outdir")
    ap.add_argument("--dpi", type=int, default=110)
    a = ap.parse_args()
    comments, rows = read_csv(os.path.join(a.outdir, "summary.csv"))
    if not rows:
        sys.exit(f"{a.outdir}/summary.csv: no cases")
    note = textwrap.fill(comments[0], 100) if comments else ""
    angles = sorted({num(r, "angle") for r in rows})
    cmap = plt.get_cmap("viridis")

    fig, axes = plt.subplots(len(angles), 2, figsize=(7.5, 3.2 * len(angles)), squeeze=False, constrained_layout=True)
    for i, th in enumerate(angles):
        rs = sorted([r for r in rows if num(r, "angle") == th], key=lambda r: num(r, "small_fraction"))
        zmax = 0
        for k, r in enumerate(rs):
            path = os.path.join(a.outdir, r["name"], "profile_centre.csv")
            if not os.path.exists(path):
                continue
            _, prof = read_csv(path)
            z = np.array([num(p, "z") for p in prof])
            c = np.array([num(p, "c") for p in prof])
            vx = np.ma.masked_where(c < 1e-2, [num(p, "Vx") for p in prof])
            filled = np.where(c > 1e-2)[0]
            if len(filled):
                zmax = max(zmax, z[min(len(z) - 1, filled[-1] + 2)])
            col = cmap(k / max(1, len(rs) - 1))
            lab = f"$\\Phi_S$ = {num(r, 'small_fraction'):g}"
            axes[i][0].plot(vx, z, color=col, label=lab)
            axes[i][1].plot(c, z, color=col, label=lab)
        for ax in axes[i]:
            ax.set_ylim(0, zmax if zmax > 0 else None)
        axes[i][0].set_ylabel(f"$z$ / D ($\\theta$ = {th:g}°, $y$ = W/2)")
        axes[i][0].set_xlabel("$V_x$ [$\\sqrt{gD}$]")
        axes[i][1].set_xlabel("packing fraction $c$")
        axes[i][1].legend(fontsize=7)
    fig.suptitle("vertical profiles at the channel centre (0.75/1.5 D mixtures)\n" + note, fontsize=7)
    out5 = os.path.join(a.outdir, "fig5_profiles.png")
    fig.savefig(out5, dpi=a.dpi)
    plt.close(fig)

    fig, axes = plt.subplots(1, len(angles), figsize=(3.8 * len(angles), 3.4), squeeze=False, constrained_layout=True)
    for i, th in enumerate(angles):
        rs = sorted([r for r in rows if num(r, "angle") == th], key=lambda r: num(r, "small_fraction"))
        p = [num(r, "small_fraction") for r in rs]
        ax = axes[0][i]
        ax.plot(p, [num(r, "mass_flow") for r in rs], "k-s", label="total")
        ax.plot(p, [num(r, "mass_flow_small") for r in rs], "b--o", label="small")
        ax.plot(p, [num(r, "mass_flow_large") for r in rs], "r--^", label="large")
        ax.set_xlabel("$\\Phi_S$")
        ax.set_title(f"$\\theta$ = {th:g}°", fontsize=9)
        if i == 0:
            ax.set_ylabel("mass flow rate $Q$ [$m^* \\sqrt{g/D}$]")
        ax.legend(fontsize=7)
    fig.suptitle("mass flow rate vs fraction of small grains\n" + note, fontsize=7)
    out6 = os.path.join(a.outdir, "fig6_mass_flow.png")
    fig.savefig(out6, dpi=a.dpi)
    plt.close(fig)
    print(f"wrote {out5}")
    print(f"wrote {out6}")


if __name__ == "__main__":
    main()
