#!/usr/bin/python3
"""Figures of case 06: tau_g against the shear rate (Eq. 23) and c_s against I."""
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

work = sys.argv[1]
d = np.genfromtxt(os.path.join(work, "rates.csv"), delimiter=",", names=True)
fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
ax = axes[0]
ax.errorbar(d["rate"], d["tau_g"], yerr=d["tau_g_err"], fmt="o", label="tau_g (ML tail fit)")
ax.errorbar(d["rate"], d["tau_hazard"], yerr=d["tau_hazard_err"], fmt="s", mfc="none",
            label="tail hazard")
r = np.geomspace(d["rate"].min(), d["rate"].max(), 10)
i = np.argmin(abs(d["rate"] - 0.1))
ax.plot(r, d["tau_g"][i] * 0.1 / r, "k--", lw=0.8, label="slope -1 (Eq. 23)")
ax.set_xscale("log")
ax.set_yscale("log")
ax.set_xlabel("shear rate")
ax.set_ylabel("tau_g")
ax.legend(fontsize=8)
ax = axes[1]
ax.errorbar(d["I"], d["c_s"], yerr=d["c_s_err"], fmt="o")
ax.set_xscale("log")
ax.set_xlabel("inertial number I")
ax.set_ylabel("c_s = tau_g gamma_dot")
fig.tight_layout()
fig.savefig(os.path.join(work, "relaxation_time.png"), dpi=110)
