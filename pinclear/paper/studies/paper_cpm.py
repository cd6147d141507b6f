"""``pinclear paper cpm``: the Cartesian parallel manipulator study (Fig. 14).

Writes ``plane_z008.csv`` / ``fig14a_pf.png`` (p_f over the ``z = 0.08`` plane, both
rules), ``fig14b_gri.csv`` / ``fig14b_gri.png`` (GRI and GCI against
``t = 2 / sqrt(2) l1`` for ``l1 + l2 = 0.15``, ``lp = min(l1, l2) / 8``, over the cuboid
of side ``d_w = min(l1, l2) / 4``), ``summary.json`` and ``view.html``.

Cuboid placement (our reading): the paper centres it at ``(d_w/2)(1, 1, 1)`` without
saying where its origin is; with the sliders on the base axes a cube at the base
origin is unreachable for most ``l1 != l2``, so the cube's corner is the home point
``h (1, 1, 1)``, ``h = (l1 + l2) / 2`` (see :func:`pinclear.paper.mechanisms.cpm_home`).
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from ..._io import write_text_atomic
from ...mechanisms.closed.grids import solve_task_grid
from ..mechanisms import cpm_home, paper_cpm
from .common import gri_of, pf_over, save_fig, say, study_options, view_html, write_csv

#: Extra, lower threshold [m] (not the paper's): with the paper's clearances the CPM's
#: errors stay well below e_max = 1e-3, so p_f is 0 there; this one shows the trends.
E_LOW = 2e-4


def run(out_dir: Path, args) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    quick, samples, seed, method = study_options(args)
    t0 = time.perf_counter()
    mech = paper_cpm()
    n = 16 if quick else 21
    xs = np.linspace(0.0, 0.12, n)
    ys = np.linspace(0.0, 0.12, n)
    g = solve_task_grid(mech, [xs, ys], fixed={2: 0.08})
    qs = list(g.q[g.usable])
    pf_c, se_c = pf_over(mech, qs, rule="closure", samples=samples, seed=seed, method=method)
    pf_p, _ = pf_over(mech, qs, rule="paper", samples=max(1000, samples // 4), seed=seed)
    pf_low, _ = pf_over(mech, qs, rule="closure", samples=samples, seed=seed, method=method, e_max=E_LOW)
    mc = np.full(g.usable.shape, np.nan)
    mc[g.usable] = pf_c
    mp = np.full(g.usable.shape, np.nan)
    mp[g.usable] = pf_p
    ml = np.full(g.usable.shape, np.nan)
    ml[g.usable] = pf_low
    rows = [
        [
            float(g.points[i][0]),
            float(g.points[i][1]),
            0.08,
            int(g.usable[i]),
            float(g.dexterity[i]),
            float(g.type1[i]),
            float(g.type2[i]),
            float(mc[i]),
            float(mp[i]),
            float(ml[i]),
        ]
        for i in np.ndindex(g.usable.shape)
    ]
    write_csv(
        out_dir / "plane_z008.csv",
        [
            "x",
            "y",
            "z",
            "usable",
            "dexterity",
            "type1",
            "type2",
            "pf_closure",
            "pf_paper",
            "pf_closure_emax_low",
        ],
        rows,
    )
    floor = 1.0 / samples
    fig, ax = plt.subplots(1, 3, figsize=(16, 4.5), layout="constrained")
    ext = [xs[0], xs[-1], ys[0], ys[-1]]
    for a, m, lab in (
        (ax[0], mc, "closure"),
        (ax[1], mp, "paper (Eq. 13)"),
        (ax[2], ml, f"closure, e_max={E_LOW:g}"),
    ):
        im = a.imshow(np.log10(np.maximum(m, floor)).T, origin="lower", extent=ext, aspect="equal")
        fig.colorbar(im, ax=a, label=f"log10 p_f (floor 1/{samples})")
        a.set_title(f"p_f at z = 0.08 m, {lab}", fontsize=10)
        a.set_xlabel("x [m]")
        a.set_ylabel("y [m]")
    save_fig(fig, out_dir / "fig14a_pf.png")
    plt.close(fig)
    # Fig. 14b: GRI against t for l1 + l2 = 0.15
    l1s = np.linspace(0.04, 0.11, 8 if quick else 11)
    nc = 3 if quick else 4
    sweep = []
    for l1 in l1s:
        l2 = 0.15 - l1
        lp = min(l1, l2) / 8.0
        m = paper_cpm(float(l1), float(l2), float(lp))
        dw = min(l1, l2) / 4.0
        h = cpm_home(l1, l2)
        axes = [np.linspace(h[k], h[k] + dw, nc) for k in range(3)]
        gg = solve_task_grid(m, axes)
        ok = gg.solved
        pf, se = pf_over(
            m, list(gg.q[ok]), rule="closure", samples=max(2000, samples // 2), seed=seed, method=method
        )
        gri, gse = gri_of(pf, se)
        pf2, se2 = pf_over(
            m,
            list(gg.q[ok]),
            rule="closure",
            samples=max(2000, samples // 2),
            seed=seed,
            method=method,
            e_max=E_LOW,
        )
        gri2, gse2 = gri_of(pf2, se2)
        gci = float(np.nanmean(gg.dexterity[ok])) if ok.any() else math.nan
        sweep.append(
            [
                float(l1),
                float(l2),
                float(lp),
                math.sqrt(2.0) * float(l1),
                gri,
                gse,
                gci,
                int(ok.sum()),
                int(ok.size),
                gri2,
                gse2,
            ]
        )
        say(
            args,
            f"CPM l1={l1:.4f} l2={l2:.4f}: GRI={gri:.4g} (+-{gse:.2g}), GCI={gci:.6f}, "
            f"{int(ok.sum())}/{ok.size} points",
        )
    write_csv(
        out_dir / "fig14b_gri.csv",
        [
            "l1",
            "l2",
            "lp",
            "t",
            "GRI",
            "GRI_se",
            "GCI",
            "n_solved",
            "n_points",
            "GRI_emax_low",
            "GRI_emax_low_se",
        ],
        sweep,
    )
    arr = np.array(sweep)
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.errorbar(arr[:, 3], arr[:, 4], yerr=arr[:, 5], marker="o", label="GRI, e_max = 1e-3")
    ax.errorbar(arr[:, 3], arr[:, 9], yerr=arr[:, 10], marker="s", label=f"GRI, e_max = {E_LOW:g}")
    ax.legend(loc="upper left", fontsize=8)
    ax.set_xlabel("t = 2/sqrt(2) l1 [m]")
    ax.set_ylabel("GRI")
    ax2 = ax.twinx()
    ax2.plot(arr[:, 3], arr[:, 6], "r--", label="GCI")
    ax2.set_ylabel("GCI", color="r")
    ax2.set_ylim(0, 1.1)
    ax.set_title("CPM: GRI and GCI, l1 + l2 = 0.15 m")
    save_fig(fig, out_dir / "fig14b_gri.png")
    plt.close(fig)
    summary = {
        "plane_usable_cells": int(g.usable.sum()),
        "plane_cells": int(g.usable.size),
        "pf_plane_max_closure": float(np.nanmax(pf_c)) if len(pf_c) else None,
        "pf_plane_max_paper": float(np.nanmax(pf_p)) if len(pf_p) else None,
        "gci_plane_min": float(np.nanmin(g.dexterity[g.usable])) if g.usable.any() else None,
        "gri_by_l1": {f"{r[0]:.4f}": r[4] for r in sweep},
        "gri_emax_low_by_l1": {f"{r[0]:.4f}": r[9] for r in sweep},
        "pf_plane_emax_low_min_max": (
            [float(np.nanmin(pf_low)), float(np.nanmax(pf_low))] if len(pf_low) else None
        ),
        "gci_by_l1": {f"{r[0]:.4f}": r[6] for r in sweep},
        "samples": samples,
        "seed": seed,
        "seconds": time.perf_counter() - t0,
    }
    write_text_atomic(out_dir / "summary.json", json.dumps(summary, indent=2))
    view_html(
        out_dir / "view.html", mech, g.points[g.usable], np.maximum(pf_c, floor), "CPM z = 0.08, closure rule"
    )
    say(args, json.dumps(summary, indent=2))
    return 0
