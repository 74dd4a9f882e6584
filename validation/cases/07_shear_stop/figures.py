#!/usr/bin/python3
"""Figures of case 07: stress before and after the stop (Figs. 8-9 style)."""
import os
import sys

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

work = sys.argv[1]
# The pre-shear (shared with cases 08 and 10) up to the stop, then the stopped branch.
ts = float(open(os.path.join(work, "stop_time.txt")).read())
pre = h5py.File(open(os.path.join(work, "preshear_file.txt")).read().strip(), "r")
f = h5py.File(open(os.path.join(work, "stop_file.txt")).read().strip(), "r")
tp = pre["series/time"][()]
keep = tp < ts - 1e-9
t = np.concatenate([tp[keep], f["series/time"][()] + ts])
s = np.concatenate([(pre["stress/contact"][()] + pre["stress/kinetic"][()])[keep],
                    f["stress/contact"][()] + f["stress/kinetic"][()]])
labels = {"xz": (0, 2), "xx": (0, 0), "yy": (1, 1), "zz": (2, 2)}
for name, window in [("stress_history", (0, t[-1])), ("stress_stop_closeup", (ts - 1, ts + 2))]:
    fig, ax = plt.subplots(figsize=(6.4, 4))
    m = (t >= window[0]) & (t <= window[1])
    for lab, (i, j) in labels.items():
        v = -0.5 * (s[:, i, j] + s[:, j, i]) if i == j else 0.5 * (s[:, i, j] + s[:, j, i])
        ax.plot(t[m], v[m], lw=0.8, label=("sigma_" if i != j else "-sigma_") + lab)
    ax.axvline(ts, color="k", lw=0.5, ls="--")
    ax.set_xlabel("time")
    ax.set_ylabel("stress (replica mean, code units)")
    ax.set_title("Shear stopped at t = %g (Figs. 8-9)" % ts)
    ax.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(work, name + ".png"), dpi=110)
