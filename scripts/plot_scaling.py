#!/usr/bin/env python3
"""Plot bench_scaling's CSV: ns per particle-step and bytes per particle against N.
   /usr/bin/python3 scripts/plot_scaling.py scaling.csv -o scaling.png"""
import argparse
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

ap = argparse.ArgumentParser(description=__doc__)
ap.add_argument("csv")
ap.add_argument("-o", "--output", default="scaling.png")
a = ap.parse_args()
lines = [l for l in open(a.csv) if not l.startswith("#")]
d = np.genfromtxt(lines, delimiter=",", names=True)
fig, ax = plt.subplots(1, 2, figsize=(9, 3.6))
ax[0].semilogx(d["particles"], d["ns_per_particle_step"], "o-")
ref = np.median(d["ns_per_particle_step"])
ax[0].axhspan(ref / 1.2, ref * 1.2, color="0.9", label="median $\\pm$ 20 %")
ax[0].set_xlabel("particles N")
ax[0].set_ylabel("ns per particle-step")
ax[0].set_ylim(bottom=0)
ax[0].legend(frameon=False)
ax[1].semilogx(d["particles"], d["bytes_per_particle"], "s-", color="C1")
ax[1].axhline(300, color="k", ls="--", lw=0.8, label="300 B target")
ax[1].set_xlabel("particles N")
ax[1].set_ylabel("bytes per particle")
ax[1].set_ylim(bottom=0)
ax[1].legend(frameon=False)
fig.suptitle("granular: chute state (35$^\\circ$, W = 40, H = 6), one thread, dt = 2e-5")
fig.tight_layout()
fig.savefig(a.output, dpi=110)
print("wrote", a.output)
