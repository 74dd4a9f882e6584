#!/usr/bin/python3
"""Figure of case 12: effective friction and coordination, enduring against LAMMPS."""
import os
import sys

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

work = sys.argv[1]
info = {}
for line in open(os.path.join(work, "runs.txt")):
    k, *v = line.split()
    info[k] = v
f = h5py.File(info["enduring"][0], "r")
t = f["series/time"][()]
s = f["stress/contact"][()]
sxz = 0.5 * (s[:, 0, 2] + s[:, 2, 0])
p = -(s[:, 0, 0] + s[:, 1, 1] + s[:, 2, 2]) / 3
z = f["series/coordination"][()]
dt = float(info["dt"][0])
lm = np.loadtxt(info["lammps"][0], comments="#")
tl = lm[:, 0] * dt
k = 50  # averages over 0.5 time units


def smooth(x):
    n = len(x) // k * k
    return x[:n].reshape(-1, k).mean(1)


fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
axes[0].plot(smooth(t), smooth(sxz) / smooth(p), label="enduring")
axes[0].plot(smooth(tl), smooth(-lm[:, 1]) / smooth(lm[:, 2]), label="LAMMPS")
axes[0].set_ylabel("sigma_xz / p (contact part)")
axes[1].plot(smooth(t), smooth(z), label="enduring")
axes[1].plot(smooth(tl), smooth(lm[:, 3]), label="LAMMPS")
axes[1].set_ylabel("coordination number")
axes[1].set_xlabel("time")
for ax in axes:
    ax.axvspan(float(info["window"][0]), float(info["window"][1]), color="0.9")
    ax.legend(fontsize=8)
axes[0].set_title("Same start, same contact law: enduring vs LAMMPS (window shaded)")
fig.tight_layout()
fig.savefig(os.path.join(work, "crosscheck.png"), dpi=110)
