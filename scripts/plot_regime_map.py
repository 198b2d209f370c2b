#!/usr/bin/python3
"""Pictures of a granular-regime-map output folder, in the style of the paper's figures 2-4.

Usage:  /usr/bin/python3 scripts/plot_regime_map.py OUTDIR [--dpi 110]

Reads OUTDIR/summary.csv and OUTDIR/<case>/fields.csv and writes
  fig2_mono_maps.png      monodisperse: packing fraction c with the streamlines of the transverse
                          flow (iso-lines of the stream function psi), and V_x, one column per angle
  fig3_bi_maps.png        bidisperse: c_L/c with streamlines, and the granular temperature T
  fig3_bi_profiles.png    bidisperse: vertical profiles of c_L/c and T at y = W/4 (paper: y = 10 D)
  fig4_centre_of_mass.png centre-of-mass height of mixture, small and large grains vs tan(theta)
Each panel title gives the angle and the regime found by the classifier. Needs Debian's
python3-matplotlib and python3-numpy (Agg backend).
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

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from plot_fields import read_fields, to_grid  # noqa: E402


def read_summary(path):
    comments, rows = [], []
    with open(path) as f:
        lines = [l for l in f]
    comments = [l[1:].strip() for l in lines if l.startswith("#")]
    body = [l for l in lines if not l.startswith("#")]
    for r in csv.DictReader(body):
        rows.append(r)
    if not rows:
        sys.exit(f"{path}: no cases")
    return comments, rows


def num(r, k):
    try:
        return float(r[k])
    except (KeyError, ValueError):
        return float("nan")


def load(outdir, name):
    path = os.path.join(outdir, name, "fields.csv")
    if not os.path.exists(path):
        return None
    _, cols = read_fields(path)
    return to_grid(cols)


def top_of_flow(z, g):
    filled = np.where(np.max(g["c"], axis=1) > 1e-2)[0]
    return z[min(len(z) - 1, filled[-1] + 2)] if len(filled) else z[-1]


def maps_figure(outdir, rows, fields, out, dpi, scale_note):
    """fields: list of (key, label, cmap, streamlines?, vmin, vmax)."""
    cases = [(r, load(outdir, r["name"])) for r in rows]
    cases = [(r, f) for r, f in cases if f is not None]
    if not cases:
        return None
    zmax = max(top_of_flow(f[1], f[2]) for _, f in cases)
    y0 = cases[0][1][0]
    aspect = (y0[-1] - y0[0]) / max(zmax, 1e-9)
    ncol = len(cases)
    fig, axes = plt.subplots(len(fields), ncol, figsize=(1.0 + 2.6 * ncol, 0.6 + len(fields) * 2.6 / aspect),
                             squeeze=False, constrained_layout=True)
    for j, (r, (y, z, g)) in enumerate(cases):
        Y, Z = np.meshgrid(y, z)
        for i, (key, label, cmap, stream, vmin, vmax) in enumerate(fields):
            ax = axes[i][j]
            field = g[key]
            if key == "cL_over_c":
                field = np.ma.masked_where(g["c"] < 1e-2, field)
            if vmax == "max":
                vmax_ = max(float(np.max(f[2][key])) for _, f in cases)
            else:
                vmax_ = vmax
            im = ax.pcolormesh(Y, Z, field, shading="auto", cmap=cmap, vmin=vmin, vmax=vmax_)
            if stream and "psi" in g and np.ptp(g["psi"]) > 0:  # streamlines inside the flow only
                ax.contour(Y, Z, np.ma.masked_where(g["c"] < 0.05, g["psi"]), levels=12, colors="k", linewidths=0.5)
            ax.set_ylim(z[0], zmax)
            ax.set_aspect("equal")
            if i == 0:
                ax.set_title(f"$\\theta$ = {num(r, 'angle'):g}°: {r.get('regime', '')}", fontsize=9)
            if j == 0:
                ax.set_ylabel("$z$ / D")
            if i == len(fields) - 1:
                ax.set_xlabel("$y$ / D")
            if j == ncol - 1:
                fig.colorbar(im, ax=axes[i, :].tolist(), label=label, shrink=0.9, pad=0.01)
    fig.suptitle(scale_note, fontsize=7)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out


def profiles_figure(outdir, rows, out, dpi, scale_note):
    cases = [(r, load(outdir, r["name"])) for r in rows]
    cases = [(r, f) for r, f in cases if f is not None]
    if not cases:
        return None
    fig, axes = plt.subplots(1, 2, figsize=(7, 3.6), sharey=True, constrained_layout=True)
    zmax = max(top_of_flow(f[1], f[2]) for _, f in cases)
    for r, (y, z, g) in cases:
        j = int(np.argmin(np.abs(y - 0.25 * (y[-1] - y[0]))))
        c = g["c"][:, j]
        cl = np.ma.masked_where(c < 1e-2, g["cL_over_c"][:, j])
        lab = f"{num(r, 'angle'):g}°"
        axes[0].plot(cl, z, label=lab)
        axes[1].plot(np.ma.masked_where(c < 1e-2, g["T"][:, j]), z, label=lab)
    axes[0].set_xlabel("$c_L/c$")
    axes[1].set_xlabel("$T$ [$m^* g D$]")
    axes[0].set_ylabel(f"$z$ / D at $y$ = W/4")
    axes[0].set_ylim(0, zmax)
    axes[0].legend(fontsize=8)
    fig.suptitle("(c, d) vertical profiles, bidisperse 0.75/1.5 D, $\\Phi_S$ = 0.5\n" + scale_note, fontsize=7)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out


def com_figure(rows, out, dpi, scale_note):
    fig, ax = plt.subplots(figsize=(5, 3.8), constrained_layout=True)
    for mix, style in (("bi", "-"), ("mono", ":")):
        rs = sorted([r for r in rows if r.get("mixture") == mix], key=lambda r: num(r, "angle"))
        if not rs:
            continue
        t = [num(r, "tan_angle") for r in rs]
        ax.plot(t, [num(r, "com_height") for r in rs], "g" + style + "^",
                label=("mixture" if mix == "bi" else "monodisperse"))
        if mix == "bi":
            ax.plot(t, [num(r, "com_height_large") for r in rs], "r--D", label="large")
            ax.plot(t, [num(r, "com_height_small") for r in rs], "b--o", label="small")
    ax.set_xlabel(r"$\tan\theta$")
    ax.set_ylabel("centre of mass $z$ / D")
    ax.legend(fontsize=8)
    ax.set_title("centre of mass vs inclination (50:50, 0.75/1.5 D)", fontsize=9)
    fig.suptitle(textwrap.fill(scale_note.replace("\n", " "), 75), fontsize=6)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("outdir")
    ap.add_argument("--dpi", type=int, default=110)
    a = ap.parse_args()
    comments, rows = read_summary(os.path.join(a.outdir, "summary.csv"))
    note = textwrap.fill(comments[0], 110) if comments else ""
    mono = sorted([r for r in rows if r.get("mixture") == "mono"], key=lambda r: num(r, "angle"))
    bi = sorted([r for r in rows if r.get("mixture") == "bi"], key=lambda r: num(r, "angle"))
    written = []
    if mono:
        written.append(maps_figure(a.outdir, mono, [("c", "packing fraction $c$", "viridis", True, 0, 0.65),
                                                    ("Vx", "$V_x$ [$\\sqrt{gD}$]", "plasma", False, 0, "max")],
                                   os.path.join(a.outdir, "fig2_mono_maps.png"), a.dpi, note))
    if bi:
        written.append(maps_figure(a.outdir, bi, [("cL_over_c", "$c_L/c$", "coolwarm", True, 0, 1),
                                                  ("T", "$T$ [$m^* g D$]", "inferno", False, 0, "max")],
                                   os.path.join(a.outdir, "fig3_bi_maps.png"), a.dpi, note))
        written.append(profiles_figure(a.outdir, bi, os.path.join(a.outdir, "fig3_bi_profiles.png"), a.dpi, note))
    written.append(com_figure(rows, os.path.join(a.outdir, "fig4_centre_of_mass.png"), a.dpi, note))
    for w in written:
        if w:
            print(f"wrote {w}")


if __name__ == "__main__":
    main()
