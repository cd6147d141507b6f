"""A closed chain: the paper's 5R five-bar, one pose, both propagation rules, a p_f map.

Run from the repository root: ``python docs/examples/closed_chain.py`` (about 15 s); it
writes ``docs/examples/closed_chain_5r_map.png``.
"""

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import pinclear

OUT = Path(__file__).resolve().parent

# --8<-- [start:pose]
E_MAX = 5e-4  # admissible error [m]
# A URDF tree plus a sidecar naming the loop closures; "paper_5r" is shipped.
mech = pinclear.load_mechanism("paper_5r", e_max=E_MAX)  # rule="closure" (default)
pose = mech.pose([1.9, 1.2])  # the active joints [rad]; the loop is closed for you
print("end effector at", np.round(pose.info["ee_position"], 4), "m")
pose = mech.pose({"point": [0.0, 0.13]})  # or an end-effector point [m]: inverse kinematics
print(
    "end effector at", np.round(pose.info["ee_position"], 4), "m; near singular:", pose.info["near_singular"]
)

ls = mech.limit_state_at(pose.q)  # linear in the clearance screws: every method applies
for method in ("mc", "exact", "sorm"):
    r = pinclear.estimate(ls, method, seed=0)
    print(f"closure rule, {method:5s} p_f = {r.p_f:.4g}")

# The paper's Eq. 12-13 (coordinate-wise minimum over the chains): Monte Carlo only.
paper = pinclear.load_mechanism("paper_5r", e_max=E_MAX, rule="paper")
r = pinclear.estimate(
    paper.limit_state_at(paper.pose({"point": [0.0, 0.13]}).q), "mc", n_samples=50_000, seed=0
)
print(f"paper rule,   mc    p_f = {r.p_f:.4g}")
# --8<-- [end:pose]

# --8<-- [start:map]
# p_f over a grid of end-effector points: inverse kinematics with continuation (one
# working mode), then the exact method at every reached point.
z = pose.info["ee_position"][2]
xs, ys = np.linspace(-0.12, 0.12, 25), np.linspace(0.0, 0.24, 25)
points = np.array([[x, y, z] for y in ys for x in xs])
ik = mech.configurations(points)
pf = np.full(len(points), np.nan)
for k in np.flatnonzero(ik.success):
    q = ik.configurations[k]
    if not mech.near_singular(q):
        pf[k] = pinclear.estimate(mech.limit_state_at(q), "exact", target_cov=0.05, seed=0).p_f
print(f"{np.isfinite(pf).sum()} of {len(points)} grid points reached away from singularities")
# --8<-- [end:map]

fig, ax = plt.subplots(figsize=(6.6, 4.6), layout="constrained")
grid = pf.reshape(len(ys), len(xs))
floor = 1e-6
im = ax.pcolormesh(
    xs, ys, np.log10(np.clip(grid, floor, 1.0)), shading="nearest", cmap="viridis", vmin=-6, vmax=0
)
ax.set_aspect("equal")
ax.set_xlabel("x [m]")
ax.set_ylabel("y [m]")
ax.set_title(f"paper 5R, closure rule, exact method, e_max = {E_MAX * 1e3:g} mm, cov = 1/3", fontsize=9)
cb = fig.colorbar(im, ax=ax, label="log10 p_f (values below 1e-6 drawn at -6)")
ax.plot(*pose.info["ee_position"][:2], "r+", ms=10, label="the one-pose example")
ax.fill([], [], facecolor="white", edgecolor="0.5", label="unreachable or near a singularity")
ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), ncols=2, fontsize=8, frameon=False)
fig.savefig(OUT / "closed_chain_5r_map.png", dpi=110)
print("wrote", OUT / "closed_chain_5r_map.png")
