"""``pinclear paper 5r``: the 5R five-bar study of the paper (Fig. 10-12).

Writes to ``out_dir``: ``workspace.csv`` (grid: usable flag, type I/II measures,
dexterity, p_f under both rules), ``fig10_workspace.png`` (usable workspace, singular
loci, MIW), ``fig11_pf.png`` (p_f over the usable workspace and the MIW),
``fig12_simplex.csv`` / ``fig12_simplex.png`` (GRI and GCI over ``L1 + L2 + L3 = 0.3``),
``summary.json`` and, when the viewer is available, ``view.html``.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from ..._io import write_text_atomic
from ...errors import PinclearError
from ...mechanisms.closed.grids import max_inscribed_circle, solve_task_grid
from ..mechanisms import paper_5r
from .common import gri_of, pf_over, save_fig, say, study_options, view_html, write_csv


def _grid(mech, n):
    reach = mech.parameters["L1"] + mech.parameters["L2"]
    l3 = mech.parameters["L3"]
    half = max(reach - l3, 1e-3)
    xs = np.linspace(-half, half, n)
    ys = np.linspace(0.0, reach, int(round(n * reach / (2 * half))) + 1)
    return xs, ys


def _design(lengths, n, samples, seed, method):
    mech = paper_5r(*lengths)
    xs, ys = _grid(mech, n)
    g = solve_task_grid(mech, [xs, ys])
    cx, cy, r = max_inscribed_circle(g.usable, xs, ys, centre_x=0.0)
    inside = g.usable & ((g.points[..., 0] - cx) ** 2 + (g.points[..., 1] - cy) ** 2 <= r * r)
    if not inside.any():
        return mech, g, (cx, cy, r), inside, np.nan, np.nan, np.nan
    pf, se = pf_over(mech, list(g.q[inside]), rule="closure", samples=samples, seed=seed, method=method)
    gri, gse = gri_of(pf, se)
    return mech, g, (cx, cy, r), inside, gri, gse, float(np.nanmean(g.dexterity[inside]))


def run(out_dir: Path, args) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    quick, samples, seed, method = study_options(args)
    t0 = time.perf_counter()
    n = 31 if quick else 45
    mech, g, (cx, cy, r), inside, gri0, gse0, gci0 = _design((0.12, 0.10, 0.08), n, samples, seed, method)
    xs, ys = g.points[:, 0, 0], g.points[0, :, 1]
    say(
        args,
        f"5R: usable workspace {int(g.usable.sum())} of {g.usable.size} cells; MIW centre "
        f"({cx:.4f}, {cy:.4f}) radius {r:.4f} m",
    )
    usable_q = list(g.q[g.usable])
    pf_c, se_c = pf_over(mech, usable_q, rule="closure", samples=samples, seed=seed, method=method)
    pf_p, se_p = pf_over(mech, usable_q, rule="paper", samples=samples // 4, seed=seed)
    pf_map = np.full(g.usable.shape, np.nan)
    pf_map[g.usable] = pf_c
    pfp_map = np.full(g.usable.shape, np.nan)
    pfp_map[g.usable] = pf_p
    rows = []
    for idx in np.ndindex(g.usable.shape):
        rows.append(
            [
                float(g.points[idx][0]),
                float(g.points[idx][1]),
                int(g.solved[idx]),
                int(g.usable[idx]),
                int(inside[idx]),
                float(g.type1[idx]),
                float(g.type2[idx]),
                float(g.dexterity[idx]),
                float(pf_map[idx]),
                float(pfp_map[idx]),
            ]
        )
    write_csv(
        out_dir / "workspace.csv",
        ["x", "y", "solved", "usable", "in_miw", "type1", "type2", "dexterity", "pf_closure", "pf_paper"],
        rows,
    )
    # Fig. 10: usable workspace, singular loci, MIW, dexterity
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.5), layout="constrained")
    ext = [xs[0], xs[-1], ys[0], ys[-1]]
    ax[0].imshow(g.usable.T, origin="lower", extent=ext, cmap="Greys", alpha=0.35, aspect="equal")
    t2 = np.where(g.solved, g.type2, np.nan)
    t1 = np.where(g.solved, g.type1, np.nan)
    ax[0].contour(xs, ys, t2.T, levels=[0.02], colors="r")
    ax[0].contour(xs, ys, t1.T, levels=[0.02], colors="b")
    ax[0].add_patch(plt.Circle((cx, cy), r, fill=False, color="g", lw=2))
    ax[0].plot([-0.08, 0.08], [0, 0], "ko")
    ax[0].set_title("usable workspace (grey), type II (red) / type I (blue) loci, MIW (green)", fontsize=8)
    im = ax[1].imshow(np.where(g.usable, g.dexterity, np.nan).T, origin="lower", extent=ext, aspect="equal")
    fig.colorbar(im, ax=ax[1], label="1/kappa(J)")
    ax[1].set_title("local dexterity over the usable workspace")
    for a in ax:
        a.set_xlabel("x [m]")
        a.set_ylabel("y [m]")
    save_fig(fig, out_dir / "fig10_workspace.png")
    plt.close(fig)
    # Fig. 11: p_f over the usable workspace and over the MIW
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.5), layout="constrained")
    floor = 1.0 / samples
    for a, mask, title in ((ax[0], g.usable, "usable workspace"), (ax[1], inside, "MIW")):
        vals = np.where(mask, np.maximum(pf_map, floor), np.nan)
        im = a.imshow(np.log10(vals).T, origin="lower", extent=ext, aspect="equal", cmap="viridis")
        a.contour(xs, ys, t2.T, levels=[0.02], colors="r")
        fig.colorbar(im, ax=a, label=f"log10 p_f (closure rule; floor 1/{samples})")
        a.set_title(f"p_f over the {title}")
        a.set_xlabel("x [m]")
        a.set_ylabel("y [m]")
    save_fig(fig, out_dir / "fig11_pf.png")
    plt.close(fig)
    # Fig. 12: GRI and GCI over the simplex L1 + L2 + L3 = 0.3
    step = 0.05 if quick else 0.0375
    nd = 15 if quick else 19
    sims = []
    skipped: list[dict] = []
    vals = np.arange(step, 0.3, step)
    designs = [
        (float(round(a, 6)), float(round(b, 6)), float(round(0.3 - a - b, 6))) for a in vals for b in vals
    ]
    designs = [d for d in designs if 0.0 < d[2] <= 0.15 + 1e-9]
    say(args, f"5R: GRI/GCI over {len(designs)} designs of the simplex")
    for lengths in designs:
        try:
            _, _, _, ins, gri, gse, gci = _design(lengths, nd, max(1000, samples // 5), seed, method)
        except PinclearError as exc:  # unassemblable designs are reported, not fatal
            print(f"  5R design {lengths}: skipped ({type(exc).__name__}: {exc})", file=sys.stderr)
            skipped.append({"lengths": list(lengths), "reason": str(exc)})
            gri = gse = gci = np.nan
            ins = np.zeros(1, bool)
        sims.append([*lengths, gri, gse, gci, int(ins.sum())])
    write_csv(out_dir / "fig12_simplex.csv", ["L1", "L2", "L3", "GRI", "GRI_se", "GCI", "n_points"], sims)
    arr = np.array(sims, dtype=float)
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.5), layout="constrained")
    for a, col, lab in ((ax[0], 3, "GRI (MIW, closure rule)"), (ax[1], 5, "GCI (MIW)")):
        ok = np.isfinite(arr[:, col])
        sc = a.scatter(arr[ok, 0], arr[ok, 1], c=arr[ok, col], s=120, marker="s", cmap="viridis")
        a.scatter(arr[~ok, 0], arr[~ok, 1], c="lightgrey", s=40, marker="x")
        fig.colorbar(sc, ax=a, label=lab)
        a.set_xlabel("L1 [m]")
        a.set_ylabel("L2 [m]  (L3 = 0.3 - L1 - L2)")
        a.set_title(lab)
    save_fig(fig, out_dir / "fig12_simplex.png")
    plt.close(fig)
    summary = {
        "lengths": {"L1": 0.12, "L2": 0.10, "L3": 0.08, "reading": "L3 = |O A_i| (half the base)"},
        "usable_cells": int(g.usable.sum()),
        "miw": {"cx": cx, "cy": cy, "r": r},
        "gri_miw_closure": gri0,
        "gri_miw_closure_se": gse0,
        "gci_miw": gci0,
        "pf_usable_max_closure": float(np.nanmax(pf_c)) if len(pf_c) else None,
        "pf_usable_max_paper": float(np.nanmax(pf_p)) if len(pf_p) else None,
        "corr_log_type2_pf": _corr(g.type2[g.usable], pf_c),
        "simplex_designs": len(designs),
        "simplex_skipped": skipped,
        "samples": samples,
        "seed": seed,
        "seconds": time.perf_counter() - t0,
    }
    write_text_atomic(out_dir / "summary.json", json.dumps(summary, indent=2, default=float))
    pts3 = np.c_[g.points[g.usable], np.zeros(int(g.usable.sum()))]
    view_html(out_dir / "view.html", mech, pts3, np.maximum(pf_c, floor), "5R, closure rule")
    say(args, json.dumps(summary, indent=2, default=float))
    return 0


def _corr(type2, pf):
    ok = np.isfinite(type2) & (pf > 0)
    if ok.sum() < 3:
        return None
    return float(np.corrcoef(np.log(type2[ok]), np.log(pf[ok]))[0, 1])
