#!/usr/bin/python3
"""Figures of case 08: stress-strain loops at T = 1e-3 and 1e-2 (Figs. 10-11 style) and the
lag and dissipation per cycle against the period."""
import os
import sys

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

work = sys.argv[1]
fig, axes = plt.subplots(1, 2, figsize=(10, 4))
for ax, tag in zip(axes, ["0.001", "0.01"]):
    # The branch is a shared run (validation/cases/branches.hpp): its merged file's path.
    merged = open(os.path.join(work, "osc_%s.run" % tag)).read().strip()
    f = h5py.File(merged[:-3] + ".replica0.h5", "r")
    t = f["series/time"][()]
    g = f["series/strain"][()]
    s = f["stress/contact"][()] + f["stress/kinetic"][()]
    sxz = 0.5 * (s[:, 0, 2] + s[:, 2, 0])
    T = float(tag)
    m = t >= T  # after the first cycle
    ax.plot(g[m] - g[m].min(), sxz[m], lw=0.8)
    ax.set_xlabel("strain since the switch")
    ax.set_ylabel("sigma_xz (replica 0)")
    ax.set_title("T = %s (Fig. %s)" % (tag, "10" if tag == "0.001" else "11"))
fig.tight_layout()
fig.savefig(os.path.join(work, "stress_strain_loops.png"), dpi=110)

d = np.loadtxt(os.path.join(work, "lock_in.txt"))
fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
a1.errorbar(d[:, 0], d[:, 7], yerr=d[:, 8], fmt="o-")
a1.set_xscale("log")
a1.set_xlabel("period T")
a1.set_ylabel("phase lag delta (rad)")
a1.axhline(0.1, color="k", lw=0.5, ls="--")
a2.errorbar(d[:, 0], d[:, 9], yerr=d[:, 10], fmt="o-")
a2.set_xscale("log")
a2.set_yscale("symlog", linthresh=1e-12)
a2.set_xlabel("period T")
a2.set_ylabel("energy dissipated per cycle and volume")
fig.tight_layout()
fig.savefig(os.path.join(work, "lag_and_loss.png"), dpi=110)
