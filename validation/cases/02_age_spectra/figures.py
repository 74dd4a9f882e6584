#!/usr/bin/python3
"""Figures of case 02: P_g for short ages (log axes, Fig. 1) and long ages (Fig. 2)."""
import os
import sys

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

work = sys.argv[1]
runs = dict(line.split() for line in open(os.path.join(work, "runs.txt")))
tc_lin, tc_hz, end_lin, end_hz = map(float, open(os.path.join(work, "plateau.txt")).read().split())
style = {"linear": ("p = 1 (linear)", "C0", tc_lin, end_lin),
         "hertz": ("p = 3/2 (Hertz)", "C3", tc_hz, end_hz)}
for tag, name in [("log", "age_spectrum_short"), ("linear", "age_spectrum_long")]:
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for model, path in runs.items():
        g = h5py.File(path, "r")["age_statistics"]
        e = g["pg_%s/edges" % tag][()]
        d = g["pg_%s/density" % tag][()]
        de = g["pg_%s/density_error" % tag][()]
        x = np.sqrt(e[:-1] * e[1:]) if tag == "log" else 0.5 * (e[:-1] + e[1:])
        lab, col, tc, end = style[model]
        m = d > 0
        ax.errorbar(x[m], d[m], yerr=de[m], fmt="o-", ms=3, lw=0.8, color=col, label=lab)
        if tag == "log":
            ax.axvline(tc, color=col, ls="--", lw=0.8)
            ax.axvline(end, color=col, ls=":", lw=0.8)
        else:
            tau = g["tail/tau_g"][0]
            a = np.linspace(2, 20, 50)
            i = np.argmin(abs(x - 5))
            ax.plot(a, d[i] * np.exp(-(a - x[i]) / tau), color=col, lw=0.6, ls="--",
                    label="exp(-a/%.2f)" % tau)
    ax.set_yscale("log")
    if tag == "log":
        ax.set_xscale("log")
        ax.axvline(2.3e-2, color="k", lw=0.5, ls="-.", label="paper's Hertz estimate 2.3e-2")
        ax.set_title("Short-age P_g (Fig. 1); dashed: t_c, dotted: plateau end")
    else:
        ax.set_title("Long-age P_g (Fig. 2)")
    ax.set_xlabel("contact age a")
    ax.set_ylabel("P_g(a)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(work, name + ".png"), dpi=110)
