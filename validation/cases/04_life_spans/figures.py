#!/usr/bin/python3
"""Figure of case 04: Eq. 11 integrated, P_g(a)/P_g(0) against 1 - F_L(a)."""
import os
import sys

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

work = sys.argv[1]
runs = dict(line.split() for line in open(os.path.join(work, "runs.txt")))
fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
for (model, path), col in zip(runs.items(), ["C0", "C3"]):
    g = h5py.File(path, "r")["age_statistics"]
    for ax, tag in zip(axes, ["log", "linear"]):
        e = g["pg_%s/edges" % tag][()]
        x = np.sqrt(e[:-1] * e[1:]) if tag == "log" else 0.5 * (e[:-1] + e[1:])
        m = g["eq11_%s/measured" % tag][()]
        me = g["eq11_%s/measured_error" % tag][()] if "eq11_%s/measured_error" % tag in g else None
        p = g["eq11_%s/predicted" % tag][()]
        ax.errorbar(x, m, yerr=me, fmt="o", ms=3, color=col, label=model + ": P_g(a)/P_g(0)")
        ax.plot(x, p, "-", color=col, lw=1, label=model + ": 1 - F_L(a)")
        ax.set_yscale("log")
        if tag == "log":
            ax.set_xscale("log")
        ax.set_xlabel("age a")
for ax in axes:
    ax.legend(fontsize=7)
axes[0].set_title("Eq. 11 integrated, short ages")
axes[1].set_title("Eq. 11 integrated, long ages")
fig.tight_layout()
fig.savefig(os.path.join(work, "eq11.png"), dpi=110)
