"""A GRI design study: one design's GRI and GCI, then the paper's 3R family (Fig. 8).

Run from the repository root: ``python docs/examples/gri_study.py`` (about 20 s); it
writes ``docs/examples/gri_study_3r.png``.
"""

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import pinclear
from pinclear.paper import paper_3r_family, paper_3r_torus

OUT = Path(__file__).resolve().parent

# --8<-- [start:one]
# One design: the shipped 3R over the torus part of the paper's Eq. 18.
robot = pinclear.load_robot("paper_3r")
mech = pinclear.SerialMechanism(robot.model, "ee", e_max=1e-3)
region = paper_3r_torus(0.15, 0.10)  # a2, d4 [m]
# The exact method resolves the small GRI of this design (Monte Carlo at 1e5 samples sees
# almost no failure); any registered method name works here.
res = pinclear.workspace_gri(mech, region, method="exact", target_cov=0.05, seed=0)
print(f"GRI = {res.gri:.3g} +- {res.std_error:.1g} over {len(res.p_f)} poses, GCI = {res.gci:.3f}")
# --8<-- [end:one]

# --8<-- [start:sweep]
# A family of designs: a2 + d4 = 0.25 m, t = sqrt(2) a2 (the paper's Fig. 8).
family = paper_3r_family(e_max=1e-3, region_n=(3, 6, 8))
ts = np.linspace(0.02, 0.33, 14)
study = pinclear.sweep("t", ts, family, method="mc", n_samples=50_000, seed=0)
for t, row in zip(ts, study.rows(), strict=True):
    print(
        f"t = {t:.3f} m: a2 = {row['a2']:.3f}, d4 = {row['d4']:.3f}, "
        f"GRI = {row['gri']:.4f}, GCI = {row['gci']:.3f}"
    )
# --8<-- [end:sweep]

fig, ax = plt.subplots(figsize=(8.2, 4.0), layout="constrained")
gri, se = study.gri, study.gri_std_error
hit = gri > 0
ax.errorbar(ts[hit], gri[hit], yerr=1.96 * se[hit], fmt="o-", color="C0", ms=4, label="GRI (95% CI)")
ax.set_yscale("log")
floor = 0.5 * gri[hit].min()
ax.plot(
    ts[~hit],
    np.full((~hit).sum(), floor),
    "v",
    color="C0",
    mfc="none",
    label="GRI = 0: no failure in any sample",
)
ax.set_xlabel("t = sqrt(2) a2 [m]   (a2 + d4 = 0.25 m)")
ax.set_ylabel("GRI (mean p_f over the region)", color="C0")
ax.axvline(0.25 / np.sqrt(2), color="0.6", ls=":", lw=1)
ax.text(
    0.25 / np.sqrt(2), 1.0, " a2 = d4", transform=ax.get_xaxis_transform(), va="top", fontsize=8, color="0.4"
)
ax2 = ax.twinx()
ax2.plot(ts, study.gci, "s--", color="C1", ms=4, label="GCI (mean 1/cond J_t)")
ax2.set_ylabel("GCI", color="C1")
ax.set_title("paper 3R family, Monte Carlo 5e4 samples per pose, e_max = 1 mm, cov = 1/3", fontsize=9)
handles = ax.get_legend_handles_labels()[0] + ax2.get_legend_handles_labels()[0]
fig.legend(handles=handles, loc="outside right upper", fontsize=8, frameon=False)
fig.savefig(OUT / "gri_study_3r.png", dpi=110)
print("wrote", OUT / "gri_study_3r.png")
