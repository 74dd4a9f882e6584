#!/usr/bin/python3
"""Figures of case 09: the calibrated law against the DEM (stop and oscillations)."""
import os
import sys

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

work = sys.argv[1]


def csv(name):
    return np.genfromtxt(os.path.join(work, name), delimiter=",", names=True)


# The stop: sigma_xz and pressure, DEM replica mean against the law.
d = csv("stop.csv")
fig, ax = plt.subplots(figsize=(6.4, 4))
ax.plot(d["t_minus_t_stop"], d["sxz_dem"], lw=0.8, label="sigma_xz DEM")
ax.plot(d["t_minus_t_stop"], d["sxz_law"], lw=1.5, label="sigma_xz law")
ax.plot(d["t_minus_t_stop"], d["p_dem"], lw=0.8, label="p DEM")
ax.plot(d["t_minus_t_stop"], d["p_law"], lw=1.5, label="p law")
ax.axvline(0, color="k", lw=0.5, ls="--")
ax.set_xlabel("time after the stop")
ax.set_ylabel("stress (code units)")
ax.set_title("Shear stop: law (calibrated on 02, 06) vs DEM (07)")
ax.legend()
fig.tight_layout()
fig.savefig(os.path.join(work, "stop_law_vs_dem.png"), dpi=110)

# Loops at the paper's two periods.
fig, axes = plt.subplots(1, 2, figsize=(10, 4))
for ax, tag in zip(axes, ["0.001", "0.01"]):
    T = float(tag)
    merged = open(os.path.join(work, "osc_%s.run" % tag)).read().strip()
    f = h5py.File(merged[:-3] + ".replica0.h5", "r")
    t = f["series/time"][()]
    g = f["series/strain"][()]
    s = f["stress/contact"][()] + f["stress/kinetic"][()]
    m = t >= T
    ax.plot(g[m] - g[m].min(), 0.5 * (s[m, 0, 2] + s[m, 2, 0]), lw=0.6, label="DEM replica 0")
    law = csv("osc_law_%s.csv" % tag)
    k = law["t"] >= T
    ax.plot(law["strain"][k], law["sxz_law"][k], lw=1.2, label="law")
    ax.set_xlabel("strain since the switch")
    ax.set_ylabel("sigma_xz")
    ax.set_title("T = %s" % tag)
    ax.legend()
fig.tight_layout()
fig.savefig(os.path.join(work, "loops_law_vs_dem.png"), dpi=110)

# Lag and storage modulus against the period (log axes where the paper's periods span decades).
o = csv("oscillation.csv")
fig, axes = plt.subplots(1, 2, figsize=(10, 4))
axes[0].errorbar(o["period"], o["lag_dem"], yerr=o["lag_dem_err"], fmt="o", label="DEM")
axes[0].plot(o["period"], o["lag_law"], "s-", label="law")
axes[0].set_xscale("log")
axes[0].set_xlabel("period T")
axes[0].set_ylabel("phase lag (rad)")
axes[0].legend()
axes[1].errorbar(o["period"], o["Gs_dem"], yerr=o["Gs_dem_err"], fmt="o", label="DEM G'")
axes[1].plot(o["period"], o["Gs_law"], "s-", label="law G'")
axes[1].set_xscale("log")
axes[1].set_yscale("log")
axes[1].set_xlabel("period T")
axes[1].set_ylabel("storage modulus")
axes[1].legend()
fig.tight_layout()
fig.savefig(os.path.join(work, "moduli_law_vs_dem.png"), dpi=110)
