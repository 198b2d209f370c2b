#!/usr/bin/python3
"""Measured and predicted segregation index X side by side (the paper's figure 7).

Usage: /usr/bin/python3 scripts/plot_segregation.py DIR/segregation_prediction.csv -o DIR/segregation.png

Reads the CSV written by examples/segregation_theory ('#' comment lines, then a header
with at least y,z,X_measured,X_predicted; optional in_region), rebuilds the (y, z) grid
from the unique coordinates and draws two maps with the same colour scale [-1/2, 1/2].
The outline of the region where the theory is applied (c > threshold) is drawn when the
in_region column is present; w0 and the metrics from the '#' header are shown in the title.
Needs numpy and matplotlib (Debian python3-matplotlib); uses the Agg backend.
"""
import argparse
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def read(path):
    comments, header, rows = [], None, []
    with open(path) as f:
        for lineno, line in enumerate(f, 1):
            s = line.strip()
            if not s:
                continue
            if s.startswith("#"):
                comments.append(s[1:].strip())
                continue
            if header is None:
                header = [h.strip() for h in s.split(",")]
                continue
            parts = s.split(",")
            if len(parts) != len(header):
                sys.exit(f"{path}:{lineno}: expected {len(header)} values, found {len(parts)}")
            try:
                rows.append([float(p) for p in parts])
            except ValueError as e:
                sys.exit(f"{path}:{lineno}: {e}")
    if header is None or not rows:
        sys.exit(f"{path}: no header or no data rows")
    for col in ("y", "z", "X_measured", "X_predicted"):
        if col not in header:
            sys.exit(f"{path}: required column '{col}' is missing")
    data = np.array(rows)
    return comments, {h: data[:, i] for i, h in enumerate(header)}


def grid(cols, name, ys, zs):
    iy = np.searchsorted(ys, cols["y"])
    iz = np.searchsorted(zs, cols["z"])
    g = np.full((len(ys), len(zs)), np.nan)
    g[iy, iz] = cols[name]
    return g


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("csv")
    ap.add_argument("-o", "--output", default="segregation.png")
    ap.add_argument("--dpi", type=int, default=150)
    a = ap.parse_args()

    comments, cols = read(a.csv)
    ys, zs = np.unique(cols["y"]), np.unique(cols["z"])
    meas = grid(cols, "X_measured", ys, zs)
    pred = grid(cols, "X_predicted", ys, zs)
    region = grid(cols, "in_region", ys, zs) if "in_region" in cols else None

    info = [c for c in comments if c.startswith("w0") or c.startswith("rms")]
    extent = [ys[0], ys[-1], zs[0], zs[-1]]
    aspect_w = 2 * (ys[-1] - ys[0]) / max(zs[-1] - zs[0], 1e-9)
    fig, axes = plt.subplots(1, 2, figsize=(min(16, 3 + 2.2 * aspect_w), 4.2), sharey=True,
                             constrained_layout=True)
    for ax, field, title in ((axes[0], meas, "(a) X measured"), (axes[1], pred, "(b) X predicted")):
        im = ax.imshow(np.ma.masked_invalid(field).T, origin="lower", extent=extent, cmap="RdBu_r",
                       vmin=-0.5, vmax=0.5, interpolation="nearest", aspect="equal")
        if region is not None and np.nanmax(region) > 0:
            ax.contour(ys, zs, np.nan_to_num(region).T, levels=[0.5], colors="k", linewidths=0.8)
        ax.set_title(title)
        ax.set_xlabel("y / D")
    axes[0].set_ylabel("z / D")
    fig.colorbar(im, ax=axes, shrink=0.9, label="X = (n_L - n_S)/(2n)")
    if info:
        fig.suptitle("; ".join(info), fontsize=8)
    fig.savefig(a.output, dpi=a.dpi)
    print(f"wrote {a.output}")


if __name__ == "__main__":
    main()
