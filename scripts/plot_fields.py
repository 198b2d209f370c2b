#!/usr/bin/python3
"""Plot coarse-grained chute cross-section fields (CSV written by granular/coarse_graining.hpp).

Usage:  /usr/bin/python3 scripts/plot_fields.py FIELDS.csv -o OUT.png [--profile-y 10]

Panels, in the style of the paper's figures 2 and 3: packing fraction c with the streamlines of the
transverse flow (iso-lines of the stream function psi, or streamlines of (Vy, Vz) if the CSV has no
psi column), streamwise velocity Vx, relative concentration of large grains c_L/c (only when the
CSV contains large grains), granular temperature T; with --profile-y, vertical profiles of c, c_L/c
and T at that y.  Needs Debian's python3-matplotlib and python3-numpy.
"""
import argparse
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def read_fields(path):
    """Return (comments, dict name -> 1-D array) from a granular fields CSV."""
    comments = []
    with open(path) as f:
        for line in f:
            if line.startswith("#"):
                comments.append(line.rstrip("\n"))
                continue
            header = line.strip().split(",")
            break
        else:
            sys.exit(f"{path}: no header row")
        data = np.loadtxt(f, delimiter=",", ndmin=2)
    if data.shape[1] != len(header):
        sys.exit(f"{path}: {data.shape[1]} columns in the rows, {len(header)} in the header")
    return comments, {name: data[:, i] for i, name in enumerate(header)}


def to_grid(cols):
    """Reshape the row-per-point columns (z fastest) into 2-D arrays indexed [iz, iy]."""
    for need in ("y", "z"):
        if need not in cols:
            sys.exit("the CSV must hold YZ fields (columns y and z)")
    y = np.unique(cols["y"])
    z = np.unique(cols["z"])
    ny, nz = len(y), len(z)
    if ny * nz != len(cols["y"]):
        sys.exit("the rows do not form a regular y-z grid")
    grid = {k: v.reshape(ny, nz).T for k, v in cols.items()}
    return y, z, grid


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("csv", help="fields CSV (YZ coordinates)")
    ap.add_argument("-o", "--output", required=True, help="output image (PNG, PDF, ...)")
    ap.add_argument("--profile-y", type=float, default=None, help="add vertical profiles at this y")
    ap.add_argument("--zmax", type=float, default=None, help="upper limit of the z axis of the maps")
    args = ap.parse_args()

    comments, cols = read_fields(args.csv)
    y, z, g = to_grid(cols)
    Y, Z = np.meshgrid(y, z)
    two_species = "n_L" in g and float(np.max(g["n_L"])) > 0.0
    zmax = args.zmax
    if zmax is None:  # crop the empty region above the flow
        filled = np.where(np.max(g["c"], axis=1) > 1e-3)[0]
        zmax = z[min(len(z) - 1, filled[-1] + 2)] if len(filled) else z[-1]

    maps = [("c", "packing fraction $c$", "viridis"), ("Vx", r"$V_x$", "plasma")]
    if two_species:
        maps.append(("cL_over_c", r"$c_L/c$", "coolwarm"))
    maps.append(("T", r"granular temperature $T$", "inferno"))
    # maps drawn to scale (aspect 1): two per row when two fit the width, so that a wide and
    # shallow cross-section does not leave half of the figure empty
    map_h = 2.3
    map_w = map_h * (y[-1] - y[0]) / max(zmax - z[0], 1e-12) + 1.0  # with its colour bar
    cols = 2 if len(maps) > 1 and 2 * map_w <= 9.0 else 1
    map_rows = (len(maps) + cols - 1) // cols
    n_rows = map_rows + (1 if args.profile_y is not None else 0)
    fig_h = map_h * map_rows + (3.0 if args.profile_y is not None else 0)
    fig = plt.figure(figsize=(9, fig_h), constrained_layout=True)
    heights = [1] * map_rows + ([1.4] if args.profile_y is not None else [])
    spec = fig.add_gridspec(n_rows, cols, height_ratios=heights)

    for row, (name, label, cmap) in enumerate(maps):
        ax = fig.add_subplot(spec[row // cols, row % cols])
        field = g[name]
        vmin, vmax = (0.0, 1.0) if name == "cL_over_c" else (None, None)
        if name == "cL_over_c":  # undefined (written as 0) where c ~ 0: mask it
            field = np.ma.masked_where(g["c"] < 1e-3, field)
        im = ax.pcolormesh(Y, Z, field, shading="auto", cmap=cmap, vmin=vmin, vmax=vmax)
        fig.colorbar(im, ax=ax, label=label, pad=0.01)
        if name in ("c", "cL_over_c"):
            if "psi" in g and np.ptp(g["psi"]) > 0:
                ax.contour(Y, Z, g["psi"], levels=14, colors="k", linewidths=0.6)
            elif np.ptp(g["Vy"]) > 0 or np.ptp(g["Vz"]) > 0:
                ax.streamplot(y, z, g["Vy"], g["Vz"], color="k", linewidth=0.6, density=1.2)
        ax.set_ylim(z[0], zmax)
        ax.set_aspect("equal")
        ax.set_ylabel("$z$")
        if row // cols == map_rows - 1 or row + cols >= len(maps):
            ax.set_xlabel("$y$")
        if args.profile_y is not None:
            ax.axvline(args.profile_y, color="w", ls="--", lw=0.8)

    if args.profile_y is not None:
        j = int(np.argmin(np.abs(y - args.profile_y)))
        sub = spec[map_rows, :].subgridspec(1, 3 if two_species else 2)
        profiles = [("c", "$c$")] + ([("cL_over_c", "$c_L/c$")] if two_species else []) + [("T", "$T$")]
        for k, (name, label) in enumerate(profiles):
            ax = fig.add_subplot(sub[0, k])
            ax.plot(g[name][:, j], z, "k-")
            if name + "_se" in g and np.all(np.isfinite(g[name + "_se"][:, j])):
                se = g[name + "_se"][:, j]
                ax.fill_betweenx(z, g[name][:, j] - se, g[name][:, j] + se, color="0.7")
            ax.set_xlabel(label)
            ax.set_ylim(z[0], zmax)
            if k == 0:
                ax.set_ylabel(f"$z$ at $y$ = {y[j]:g}")
    title = [c[2:] for c in comments if c.startswith("# kernel") or c.startswith("# cutoff") or c.startswith("# snapshots")]
    fig.suptitle(", ".join(title), fontsize=9)
    fig.savefig(args.output, dpi=130)
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
