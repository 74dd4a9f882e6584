#!/usr/bin/python3
"""Figure of case 01: normal force against time during the four collisions."""
import csv
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

work = sys.argv[1]
rows = list(csv.DictReader(open(os.path.join(work, "collisions.csv"))))
fig, ax = plt.subplots(figsize=(6.4, 4))
for name in ["linear", "linear_notension", "hertz_undamped", "hertz_damped"]:
    t = [float(r["t"]) for r in rows if r["case"] == name]
    f = [float(r["force"]) for r in rows if r["case"] == name]
    ax.plot(t, f, label=name.replace("_", " "))
ax.axhline(0, color="k", lw=0.5)
ax.set_xlabel("time since contact, t")
ax.set_ylabel("normal force F_n (spring + dashpot)")
ax.set_title("Binary collisions at v = 0.2 (Eq. 8)")
ax.legend()
fig.tight_layout()
fig.savefig(os.path.join(work, "collision_force.png"), dpi=110)
