#!/usr/bin/python3
"""Figures of case 11: Couette torque relaxation, loops and the shear band."""
import os
import sys

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

work = sys.argv[1]
files = open(os.path.join(work, "files.txt")).read().split()
t_steady = 20.0

# Torque after the stop, log-log (power law: a straight line) and log-linear (logarithmic law).
f = h5py.File(files[2], "r")
t = f["torque/time"][()]
T = f["torque/wall"][()]
m = t > t_steady + 1e-9
fig, axes = plt.subplots(1, 2, figsize=(10, 4))
axes[0].plot(t, T, lw=1)
axes[0].axvline(t_steady, color="k", lw=0.5, ls="--")
axes[0].set_xlabel("time")
axes[0].set_ylabel("torque on the inner cylinder")
axes[1].loglog(t[m] - t_steady, T[m], lw=1)
axes[1].set_xlabel("time after the stop")
axes[1].set_ylabel("torque")
fig.tight_layout()
fig.savefig(os.path.join(work, "torque_relaxation.png"), dpi=110)

# Shear-rate profiles at the end of the steady shear on the three meshes (radial subdivisions
# s: h halves from one to the next), the band edge of each marked.
fig, ax = plt.subplots(figsize=(6.4, 4))
for i, path in enumerate(files[:3]):
    h = h5py.File(path, "r")
    g = h["profiles"]
    s = os.path.basename(path).split("_s")[-1].split(".")[0]
    band = g["band_width"][0]
    line, = ax.plot(g["r"][()], np.abs(g["shear_rate"][0]),
                    label="subdivisions %s, %d dofs (band %.4f)" % (s, h["mesh"].attrs["dofs"], band))
    ax.axvline(g["r"][0] - 0.5 * (g["r"][1] - g["r"][0]) + band, color=line.get_color(), lw=0.6,
               ls=":")
ax.set_yscale("log")
ax.set_xlabel("r")
ax.set_ylabel("|shear rate|")
ax.legend()
fig.tight_layout()
fig.savefig(os.path.join(work, "shear_band.png"), dpi=110)

# Torque-angle loops.
k = h5py.File(files[3], "r")
t = k["torque/time"][()]
m = t > t_steady + 1.0
fig, ax = plt.subplots(figsize=(6.4, 4))
ax.plot(k["torque/angle"][()][m], k["torque/wall"][()][m], lw=1)
ax.set_xlabel("angle of the inner cylinder")
ax.set_ylabel("torque")
ax.set_title("Oscillation T = 1 after steady shear")
fig.tight_layout()
fig.savefig(os.path.join(work, "torque_angle_loops.png"), dpi=110)
