# %% [markdown]
# # The MEKF in Basilisk: error and 3σ
#
# Cells for Jupyter or an editor that runs `# %%` cells (or run the file with
# `python`). Flies `basilisk_mekf.fly` — Basilisk's spacecraft and sensor models with
# `mekf.basilisk.MekfNav` in the loop — once with the star tracker alone and once with
# every sensor, on the same seed, and plots each axis's error with the filter's ±3σ.
# `MEKF_MINUTES` sets the flight length (default 30), `MEKF_PLOT` the PNG written.

# %%
import math
import os
import pathlib
import sys

import matplotlib

if "ipykernel" not in sys.modules:
    matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent) if "__file__" in globals() else ".")
import basilisk_mekf as bm  # noqa: E402

MINUTES = float(os.environ.get("MEKF_MINUTES", "30"))
# Scored after the gyro bias has settled: from 300 s, or from half a shorter flight.
FROM_S = min(300.0, MINUTES * 30.0)
PLOT = os.environ.get("MEKF_PLOT", "basilisk_mekf.png")
DEG = math.pi / 180

# %% Fly both sensor sets on seed 1.
runs = {name: bm.fly(sensors, 1, MINUTES * 60.0, FROM_S) for name, sensors in [("star tracker", ("star",)), ("all sensors", ("star", "sun", "mag"))]}
floor = bm.floor_for(bm.FIGURES)
for name, f in runs.items():
    rms = f.rms_rad() / DEG
    print(f"{name:13s} RMS x/y/z {rms[0]:.5f} / {rms[1]:.5f} / {rms[2]:.5f} deg, mean NEES {f.nees.mean():.3f}")
print(f"single-axis Riccati floor {floor / DEG:.5f} deg")

# %% Error and ±3σ per axis, arcsec.
fig, axes = plt.subplots(3, 2, sharex=True, sharey=True, figsize=(11, 7))
for col, (name, f) in enumerate(runs.items()):
    for i in range(3):
        ax = axes[i, col]
        ax.plot(f.t_s, f.error_rad[:, i] / DEG * 3600, lw=0.4, label="error")
        ax.plot(f.t_s, 3 * f.sigma_rad[:, i] / DEG * 3600, "r", lw=0.8, label="±3σ")
        ax.plot(f.t_s, -3 * f.sigma_rad[:, i] / DEG * 3600, "r", lw=0.8)
        ax.axhline(3 * floor / DEG * 3600, color="k", ls=":", lw=0.8, label="3 × floor")
        ax.set_ylabel(f"{'xyz'[i]}, arcsec")
    axes[0, col].set_title(name)
    axes[-1, col].set_xlabel("time, s")
axes[0, 0].legend(loc="upper right", fontsize=8)
fig.suptitle("MEKF in Basilisk: attitude error about the body axes and the filter's 3σ")
fig.tight_layout()
fig.savefig(PLOT, dpi=110)
print(f"wrote {PLOT}")
