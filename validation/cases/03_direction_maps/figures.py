#!/usr/bin/python3
"""Figures of case 03: the direction maps [P_d] of four age groups (Figs. 3-6)."""
import os
import sys

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

work = sys.argv[1]
runs = dict(line.split() for line in open(os.path.join(work, "runs.txt")))
g = h5py.File(runs["linear"], "r")["age_statistics/directions"]
d = g["density"][()]
groups = g["groups"][()]
fig, axes = plt.subplots(2, 2, figsize=(10, 6.5))
for k, ax in enumerate(axes.flat):
    if k >= len(d):
        break
    im = ax.imshow(d[k], origin="upper", extent=[0, 2, 1, 0], aspect="auto", cmap="Greys")
    fig.colorbar(im, ax=ax, shrink=0.8)
    ax.plot([0, 1, 2], [0.5, 0.5, 0.5], "bs", ms=6, label="stagnation")
    ax.plot([0, 1], [0.75, 0.25], "r^", ms=6, label="principal compression")
    ax.plot([0, 1], [0.1, 0.9], "gv", ms=6, label="downwind (0.1pi, 0)")
    ax.plot([1, 0, 2], [0.1, 0.9, 0.9], "mo", ms=5, label="upwind (0.1pi, pi)")
    lo, hi = groups[k]
    ax.set_title("ages %g to %g (Fig. %d)" % (lo, hi, 3 + k))
    ax.set_xlabel("phi / pi (from +x, flow)")
    ax.set_ylabel("theta / pi (from +z)")
axes.flat[0].legend(fontsize=7, loc="lower right")
fig.tight_layout()
fig.savefig(os.path.join(work, "direction_maps.png"), dpi=100)
