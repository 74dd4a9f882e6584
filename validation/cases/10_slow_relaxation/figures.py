#!/usr/bin/python3
"""Figures of case 10: sigma_xz after the stop, with and without kicks, on a log time axis,
with the power-law and logarithmic fits of branch 0."""
import os
import sys

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

work = sys.argv[1]
fig, ax = plt.subplots(figsize=(6.4, 4))
tb = 0.5
# The kicked and unkicked branches are shared runs (validation/cases/branches.hpp).
runs = dict(zip(["kicked", "still"], open(os.path.join(work, "runs.txt")).read().split()))
for name, style in [("kicked", "-"), ("still", "--")]:
    for r in range(256):  # one replica file per branch (pre-shear state)
        path = runs[name][:-3] + ".replica%d.h5" % r
        if not os.path.exists(path):
            break
        f = h5py.File(path, "r")
        t = f["stress/time"][()]
        s = f["stress/contact"][()] + f["stress/kinetic"][()]
        sxz = 0.5 * (s[:, 0, 2] + s[:, 2, 0])
        m = t >= tb
        ax.plot(t[m], sxz[m], style, lw=0.7, label="%s %d" % (name, r) if r < 2 else None)
        if name == "kicked" and r == 0:
            x = np.log(t[m] / tb)
            p = np.polyfit(x, np.log(sxz[m]), 1)
            q = np.polyfit(x, sxz[m], 1)
            ax.plot(t[m], np.exp(np.polyval(p, x)), "k-", lw=1.2, label="power law (Eq. 28)")
            ax.plot(t[m], np.polyval(q, x), "k:", lw=1.2, label="logarithmic (Eq. 30)")
ax.set_xscale("log")
ax.set_xlabel("time after the stop")
ax.set_ylabel("sigma_xz")
ax.set_title("Slow relaxation under perturbations (Sec. IV)")
ax.legend(fontsize=7)
fig.tight_layout()
fig.savefig(os.path.join(work, "slow_relaxation.png"), dpi=110)

# Eq. 24 on the contacts: h(a) a against the age (constant = c_p under Eq. 24), pooled over the
# kicked branches (hazard.csv, written by the driver).
hz = os.path.join(work, "hazard.csv")
if os.path.exists(hz):
    d = np.loadtxt(hz, delimiter=",", skiprows=1, ndmin=2)
    fig, ax = plt.subplots(figsize=(6.4, 4))
    ax.errorbar(d[:, 2], d[:, 5], yerr=d[:, 6], fmt="o", label="DEM, kicked (pooled branches)")
    ax.set_xscale("log")
    ax.set_xlabel("contact age a")
    ax.set_ylabel("breakage rate x age, h(a) a")
    ax.axhline(np.sum(d[:, 3]) / np.sum(d[:, 4] / d[:, 2]), color="k", ls="--",
               label="c_p (Eq. 24: h = c_p / a)")
    ax.set_title("Breakage at perturbed rest (Eq. 24)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(work, "hazard.png"), dpi=110)
