#!/usr/bin/python3
"""Figures of case 07: stress before and after the stop (Figs. 8-9 style), the mean over the
branches (every pre-shear state stopped) with each branch's sigma_xz in grey."""
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

work = sys.argv[1]
# history.csv (driver.cpp): t (stop at 0), the branch-mean sigma_xz, sigma_xx, sigma_yy,
# sigma_zz, then sigma_xz of each branch.
d = np.genfromtxt(os.path.join(work, "history.csv"), delimiter=",", names=True)
t = d["t"]
branches = [n for n in d.dtype.names if n.startswith("sxz_")]
for name, window in [("stress_history", (t[0], t[-1])), ("stress_stop_closeup", (-1, 2))]:
    fig, ax = plt.subplots(figsize=(6.4, 4))
    m = (t >= window[0]) & (t <= window[1])
    for b in branches:
        ax.plot(t[m], d[b][m], color="0.8", lw=0.5)
    ax.plot(t[m], d["sxz"][m], lw=1.0, label="sigma_xz")
    for lab in ["sxx", "syy", "szz"]:
        ax.plot(t[m], -d[lab][m], lw=0.8, label="-sigma_" + lab[1:])
    ax.axvline(0.0, color="k", lw=0.5, ls="--")
    ax.set_xlabel("time after the stop")
    ax.set_ylabel("stress (mean of %d branches; grey: each sigma_xz)" % len(branches))
    ax.set_title("Shear stopped (Figs. 8-9)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(work, name + ".png"), dpi=110)
