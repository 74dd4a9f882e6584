#!/usr/bin/python3
"""Figure of case 05: formation and breakage rates per particle against time (Fig. 7)."""
import os
import sys

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

work = sys.argv[1]
runs = dict(line.split() for line in open(os.path.join(work, "runs.txt")))
fig, axes = plt.subplots(len(runs), 1, figsize=(7, 3.2 * len(runs)), sharex=True)
for ax, (model, path) in zip(np.atleast_1d(axes), runs.items()):
    f = h5py.File(path, "r")
    t = f["series/time"][()]
    k = 10  # average over 10 sample intervals (0.1 time units)
    n = len(t) // k * k
    tt = t[:n].reshape(-1, k).mean(1)
    for name, ls in [("formation_rate", "-"), ("breakage_rate", "--")]:
        v = f["series/" + name][()][:n].reshape(-1, k).mean(1)
        ax.plot(tt, v, ls, lw=0.8, label=name.replace("_", " "))
    ax.axvline(f["age_statistics"].attrs["window_start"], color="k", lw=0.5)
    ax.set_yscale("log")
    ax.set_ylabel("per particle per unit time")
    ax.set_title("%s model (Fig. 7); window from the vertical line" % model)
    ax.legend(fontsize=8)
np.atleast_1d(axes)[-1].set_xlabel("time")
fig.tight_layout()
fig.savefig(os.path.join(work, "rates.png"), dpi=110)
