#!/usr/bin/env python3
"""Plot bench_scaling's CSV: ns per particle-step and bytes per particle against N.
   /usr/bin/python3 scripts/plot_scaling.py scaling.csv [more.csv ...] [--labels A B ...] -o scaling.png
   Several CSVs are drawn as several curves (the first one sets the +-20 % band). Where the CSV
   has bench_scaling's memory-floor column, the floor (one streaming sweep over the bytes a
   step must move, on the same threads) is drawn dashed in the curve's colour."""
import argparse
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

ap = argparse.ArgumentParser(description=__doc__)
ap.add_argument("csv", nargs="+")
ap.add_argument("--labels", nargs="+", help="one label per CSV")
ap.add_argument("-o", "--output", default="scaling.png")
a = ap.parse_args()
if a.labels is not None and len(a.labels) != len(a.csv):
    ap.error(f"--labels: {len(a.labels)} labels for {len(a.csv)} CSV files (need one per file)")
labels = a.labels or [None] * len(a.csv)
# thread counts from the CSV headers ("..., 2 threads"); named in the title when all are equal
counts = set()
for path in a.csv:
    head = open(path).readline()
    counts.add(next((w for w, nxt in zip(head.split(), head.split()[1:]) if nxt.rstrip(",") in ("thread", "threads")), "?"))
threads_note = "" if len(counts) != 1 else (", one thread" if counts == {"1"} else f", {counts.pop()} threads")
fig, ax = plt.subplots(1, 2, figsize=(9, 3.6))
for n, (path, label) in enumerate(zip(a.csv, labels)):
    lines = [l for l in open(path) if not l.startswith("#")]
    d = np.genfromtxt(lines, delimiter=",", names=True)
    ax[0].semilogx(d["particles"], d["ns_per_particle_step"], "o-", color=f"C{n}", label=label)
    if "floor_ns_per_particle_sweep" in d.dtype.names:
        ax[0].semilogx(d["particles"], d["floor_ns_per_particle_sweep"], "--", color=f"C{n}", lw=1,
                       label="memory floor: one sweep" + (f" ({label})" if label else ""))
    if n == 0:
        ref = np.median(d["ns_per_particle_step"])
        ax[0].axhspan(ref / 1.2, ref * 1.2, color="0.9", label="median $\\pm$ 20 %" + (f" ({label})" if label else ""))
    ax[1].semilogx(d["particles"], d["bytes_per_particle"], "s-", color=f"C{n}", label=label)
ax[0].set_xlabel("particles N")
ax[0].set_ylabel("ns per particle-step")
ax[0].set_ylim(bottom=0)
ax[0].legend(frameon=False, fontsize=8)
ax[1].axhline(300, color="k", ls="--", lw=0.8, label="300 B target")
ax[1].set_xlabel("particles N")
ax[1].set_ylabel("bytes per particle")
ax[1].set_ylim(bottom=0)
ax[1].legend(frameon=False, fontsize=8)
fig.suptitle("granular: chute state (35$^\\circ$, W = 40, H = 6), dt = 2e-5" + threads_note)
fig.tight_layout()
fig.savefig(a.output, dpi=110)
print("wrote", a.output)
