"""``pinclear paper cpm``: the Cartesian parallel manipulator study (Fig. 14).

Writes ``plane_z008.csv`` / ``fig14a_pf.png`` (p_f over the ``z = 0.08`` plane, both
rules), ``fig14b_gri.csv`` / ``fig14b_gri.png`` (GRI and GCI against
``t = 2 / sqrt(2) l1`` for ``l1 + l2 = 0.15``, ``lp = min(l1, l2) / 8``, over the cuboid
of side ``d_w = min(l1, l2) / 4``), ``summary.json`` and ``view.html``. Every CSV opens
with ``#`` lines and every figure with a caption line recording the settings.

Cuboid placement (our reading): the paper centres it at ``(d_w/2)(1, 1, 1)`` without
saying where its origin is; with the sliders on the base axes a cube at the base
origin is unreachable for most ``l1 != l2``, so the cube's corner is the home point
``h (1, 1, 1)``, ``h = (l1 + l2) / 2`` (see :func:`pinclear.paper.mechanisms.cpm_home`).
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

from ...mechanisms.closed.grids import GridSolution, solve_task_grid
from ...plots import annotate, map_note
from ...plots.style import (
    ZERO_COLOUR,
    caption,
    legend_outside,
    pf_map_image,
    pyplot,
    robust_pf_scale,
    zero_floor_legend,
)
from ..mechanisms import cpm_home, paper_cpm
from .common import (
    StudySettings,
    gri_of,
    map_designs,
    pf_over,
    save_fig,
    say,
    settings_from_args,
    view_html,
    write_csv,
    write_summary,
)
from .staged import Part, StudyPlan, design_pilot, run_without_store

#: Extra, lower threshold [m] (not the paper's): with the paper's clearances the CPM's
#: errors stay well below e_max = 1e-3, so p_f is 0 there; this one shows the trends.
E_LOW = 2e-4


def _pf(s, mech, qs, *, rule=None, e_max=None, samples=None):
    return pf_over(
        mech,
        qs,
        rule=rule or s.rule,
        samples=samples or s.samples,
        seed=s.seed,
        method=s.method if (rule or s.rule) == "closure" else None,
        clearance=s.clearance,
        e_max=e_max or s.e_max,
        model=s.model if (rule or s.rule) == "closure" else "linear",
    )


def _plane_grid(s):
    mech = paper_cpm()
    xs = np.linspace(0.0, 0.12, 16 if s.quick else 21)
    return mech, xs


#: The three maps of the plane: key -> options of :func:`_pf` (samples as a function of s).
_PLANE_MAPS = ("run", "paper", "low")


def _plane_options(s, key: str) -> dict:
    return {
        "run": {},
        "paper": {"rule": "paper", "samples": max(1000, s.samples // 4)},
        "low": {"e_max": E_LOW},
    }[key]


def _plane_chunk(payload) -> tuple[dict, dict]:
    """p_f over the plane z = 0.08 (the run's rule, the paper's rule, the low e_max): a chunk."""
    (s,) = payload
    t0 = time.perf_counter()
    mech, xs = _plane_grid(s)
    g = solve_task_grid(mech, [xs, xs.copy()], fixed={2: 0.08})
    qs = list(g.q[g.usable])
    arrays = {f"grid_{k}": getattr(g, k) for k in GridSolution.__dataclass_fields__}
    for key in _PLANE_MAPS:
        arrays[f"pf_{key}"] = _pf(s, mech, qs, **_plane_options(s, key))[0]
    return arrays, {"seconds": time.perf_counter() - t0}


def _plane(s, arrays: dict, out_dir: Path) -> dict:
    """The plane from its stored chunk; writes ``plane_z008.csv``."""
    mech, xs = _plane_grid(s)
    g = GridSolution(**{k: arrays[f"grid_{k}"] for k in GridSolution.__dataclass_fields__})
    maps = {}
    for key in _PLANE_MAPS:
        pf = arrays[f"pf_{key}"]
        grid = np.full(g.usable.shape, np.nan)
        grid[g.usable] = pf
        maps[key] = (pf, grid)
    rows = [
        [float(g.points[i][0]), float(g.points[i][1]), 0.08, int(g.usable[i]), float(g.dexterity[i])]
        + [float(g.type1[i]), float(g.type2[i])]
        + [float(maps[k][1][i]) for k in ("run", "paper", "low")]
        for i in np.ndindex(g.usable.shape)
    ]
    head = ["x", "y", "z", "usable", "dexterity", "type1", "type2", f"pf_{s.rule}", "pf_paper"]
    write_csv(out_dir / "plane_z008.csv", head + [f"pf_{s.rule}_emax_low"], rows, s.meta("paper_cpm"))
    return dict(mech=mech, g=g, xs=xs, maps=maps)


def _fig14a(s, p: dict, path: Path) -> None:
    plt = pyplot()
    xs = p["xs"]
    ext = [xs[0], xs[-1], xs[0], xs[-1]]
    fig, ax = plt.subplots(1, 3, figsize=(16, 5.0), layout="constrained")
    panels = (
        ("run", f"rule {s.rule}, e_max = {s.e_max * 1e3:g} mm", s.samples),
        ("paper", f"rule paper (Eq. 13), e_max = {s.e_max * 1e3:g} mm", max(1000, s.samples // 4)),
        ("low", f"rule {s.rule}, e_max = {E_LOW * 1e3:g} mm (not the paper's)", s.samples),
    )
    for a, (key, lab, n) in zip(ax, panels, strict=True):
        pf, grid = p["maps"][key]
        meta = s.meta("paper_cpm", samples=n, method=None if key == "paper" else s.method)
        scale = robust_pf_scale(pf, meta)
        im = pf_map_image(a, grid, ext, scale)
        note = map_note(pf, "p_f", log=True)
        if np.any(np.asarray(pf, float) > 0):
            fig.colorbar(im, ax=a, label="p_f (2-98% of the values)", extend="both", shrink=0.85)
        if note is not None:  # no colour to read: say what the panel shows instead
            samples = f" (no failure in {meta.samples:g} samples per pose)" if meta.samples else ""
            annotate(a, note + samples)
        zero_floor_legend(a, scale, pf)
        a.set_title(lab, fontsize=10)
        a.set_xlabel("x [m]")
        a.set_ylabel("y [m]")
    fig.suptitle("CPM: p_f over the plane z = 0.08 m (paper Fig. 14a)", fontsize=11)
    caption(fig, s.meta("paper_cpm"), extra="grey: p_f = 0 exactly; pink: below the floor 1/n")
    save_fig(fig, path)


def _design_row(s, l1: float, nc: int, samples: int) -> list:
    """One design of the l1 + l2 = 0.15 sweep: GRI at e_max and at E_LOW, GCI."""
    l2 = 0.15 - l1
    lp = min(l1, l2) / 8.0
    m = paper_cpm(float(l1), float(l2), float(lp))
    dw = min(l1, l2) / 4.0
    h = cpm_home(l1, l2)
    gg = solve_task_grid(m, [np.linspace(h[k], h[k] + dw, nc) for k in range(3)])
    ok = gg.solved
    gri, gse = gri_of(*_pf(s, m, list(gg.q[ok]), samples=samples))
    gri2, gse2 = gri_of(*_pf(s, m, list(gg.q[ok]), samples=samples, e_max=E_LOW))
    gci = float(np.nanmean(gg.dexterity[ok])) if ok.any() else math.nan
    t = math.sqrt(2.0) * float(l1)
    return [float(l1), float(l2), float(lp), t, gri, gse, gci, int(ok.sum()), int(ok.size), gri2, gse2]


def _design_chunk(payload) -> tuple[dict, dict]:
    """:func:`_design_row` of one ``(settings, l1, nc, samples)`` payload (a chunk)."""
    t0 = time.perf_counter()
    row = _design_row(*payload)
    return {"row": np.array(row, float)}, {"seconds": time.perf_counter() - t0}


def _rows(outputs) -> list[list]:
    """The sweep's rows from its stored chunks (counts as integers)."""
    rows = []
    for arrays, _ in outputs:
        r = [float(v) for v in arrays["row"]]
        rows.append(r[:7] + [int(r[7]), int(r[8])] + r[9:])
    return rows


def gri_table(s, l1s, nc: int, samples: int, *, client=None, progress=None) -> list[list]:
    """The rows of the ``l1 + l2 = 0.15`` sweep (Fig. 14b), one chunk per design.

    Args:
        s: The run's :class:`~pinclear.paper.studies.common.StudySettings`.
        l1s: The ``l1`` values [m].
        nc: Grid points per side of each design's cuboid.
        samples: Samples per pose.
        client: A ``distributed.Client`` (None: in-process).
        progress: Called with ``(designs done, designs)``.
    """
    payloads = [(s, float(l1), int(nc), int(samples)) for l1 in l1s]
    return _rows(map_designs(_design_chunk, payloads, client=client, progress=progress))


def _sweep_samples(s) -> int:
    return max(2000, s.samples // 2)


def _plane_pilot(s):
    """``(poses, pilot)`` of the plane's three maps, on the usable cells of a coarse grid."""
    mech, xs = _plane_grid(s)
    coarse = solve_task_grid(mech, [xs[::4], xs[::4]], fixed={2: 0.08})
    qs = list(coarse.q[coarse.usable])
    poses = round(xs.size**2 * float(coarse.usable.mean()))

    def pilot(p: int, n: int) -> None:
        sub = (qs * p)[:p]
        for key in _PLANE_MAPS:
            opts = _plane_options(s, key)
            opts["samples"] = max(1, n // 4) if key == "paper" else n
            _pf(s, mech, sub, **opts)

    return (poses if qs else 0), pilot


def _design_at(payload, n: int) -> None:
    """One design of the sweep at ``n`` samples per pose (both thresholds; the pilot's unit)."""
    s, l1, nc, _ = payload
    _design_row(s, l1, nc, n)


def plan(args) -> StudyPlan:
    """The CPM study's parts: the plane (one chunk), one chunk per design of the sweep."""
    s = settings_from_args(args, quick_samples=4000, samples=20000)
    poses, plane_pilot = _plane_pilot(s)
    l1s = np.linspace(0.04, 0.11, 8 if s.quick else 11)
    payloads = [(s, float(l1), 3 if s.quick else 4, _sweep_samples(s)) for l1 in l1s]
    plane = Part("plane", _plane_chunk, [(s,)], pilot=plane_pilot, poses=poses, samples=s.samples)
    designs = Part(
        "designs",
        _design_chunk,
        payloads,
        pilot=design_pilot(payloads, _design_at),
        poses=len(payloads),
        samples=_sweep_samples(s),
        unit="design",
    )
    return StudyPlan(settings=s, parts=(plane, designs), samples=s.samples)


def _own_range(ax, v, label: str) -> None:
    """A linear axis on the spread of ``v`` (a constant shown as one, not as noise)."""
    v = np.asarray(v, float)
    lo, hi = float(np.nanmin(v)), float(np.nanmax(v))
    pad = (hi - lo) * 0.5 if hi - lo > 1e-9 * max(abs(hi), 1.0) else 0.05 * max(abs(hi), 1e-12)
    ax.set_ylim(lo - pad, hi + pad)
    ax.ticklabel_format(axis="y", useOffset=False, style="plain")
    ax.set_ylabel(
        label + ("" if hi - lo > 1e-9 * max(abs(hi), 1.0) else f"\n(constant {hi:.6g})"), fontsize=9
    )


def _gri_panel(ax, t, g, se, samples: int, lab: str, log: bool) -> None:
    """GRI against t: positive values with error bars, zeros marked apart."""
    pos = g > 0
    if pos.any():
        ax.errorbar(t[pos], g[pos], yerr=se[pos], marker="o", ms=4, capsize=2, label=f"GRI, {lab}")
    if not pos.any():  # no failure anywhere: zeros on a linear axis, said on the panel
        ax.plot(t, np.zeros(len(t)), "v", color=ZERO_COLOUR, mec="0.3", ms=7, label=f"GRI = 0, {lab}")
        ax.set_ylim(-1.0 / samples, 5.0 / samples)
        ax.set_ylabel("GRI", fontsize=9)
        annotate(ax, f"GRI = 0 at every design ({lab}): no failure in {samples:g} samples per pose", y=0.6)
    elif (~pos).any():
        at = 1.0 / samples
        ax.plot(
            t[~pos],
            np.full((~pos).sum(), at),
            "v",
            color="0.5",
            ms=6,
            label=f"GRI = 0 (drawn at 1/{samples:g})",
        )
    if pos.any() and log:
        ax.set_yscale("log")
        ax.set_ylabel("GRI (log)", fontsize=9)
    elif pos.any():
        _own_range(ax, g[pos], "GRI (own range)")
    legend_outside(ax, where="right")


def _fig14b(s, arr: np.ndarray, samples: int, path: Path) -> None:
    plt = pyplot()
    fig, ax = plt.subplots(3, 1, figsize=(8.6, 7.6), sharex=True, layout="constrained")
    t = arr[:, 3]
    _gri_panel(ax[0], t, arr[:, 4], arr[:, 5], samples, f"e_max = {s.e_max * 1e3:g} mm", log=True)
    _gri_panel(ax[1], t, arr[:, 9], arr[:, 10], samples, f"e_max = {E_LOW * 1e3:g} mm", log=False)
    ax[2].plot(t, arr[:, 6], "r--o", ms=3, label="GCI")
    _own_range(ax[2], arr[:, 6], "GCI")
    legend_outside(ax[2], where="right")
    ax[2].set_xlabel("t = 2/sqrt(2) l1 [m]")
    fig.suptitle("CPM: GRI and GCI, l1 + l2 = 0.15 m (paper Fig. 14b)", fontsize=11)
    caption(fig, s.meta("paper_cpm", samples=samples))
    save_fig(fig, path)


def build(out_dir: Path, plan_: StudyPlan[StudySettings], results: dict, args) -> int:
    """Write the CPM study's figures, CSVs and summary into ``out_dir`` from its chunks."""
    out_dir = Path(out_dir)
    s = plan_.settings
    p = _plane(s, results["plane"][0][0], out_dir)
    _fig14a(s, p, out_dir / "fig14a_pf.png")
    samples = _sweep_samples(s)
    sweep = _rows(results["designs"])
    for r in sweep:
        say(args, f"CPM l1={r[0]:.4f} l2={r[1]:.4f}: GRI={r[4]:.4g} (+-{r[5]:.2g}), GCI={r[6]:.6f}")
    head = [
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
    ]
    write_csv(out_dir / "fig14b_gri.csv", head, sweep, s.meta("paper_cpm", samples=samples))
    _fig14b(s, np.array(sweep), samples, out_dir / "fig14b_gri.png")
    g, (pf_c, _), (pf_p, _), (pf_low, _) = p["g"], p["maps"]["run"], p["maps"]["paper"], p["maps"]["low"]
    summary = {
        "settings": s.record(),
        "e_max_low": E_LOW,
        "plane_usable_cells": int(g.usable.sum()),
        "plane_cells": int(g.usable.size),
        "pf_plane_max_closure": float(np.nanmax(pf_c)) if len(pf_c) else None,
        "pf_plane_max_paper": float(np.nanmax(pf_p)) if len(pf_p) else None,
        "gci_plane_min": float(np.nanmin(g.dexterity[g.usable])) if g.usable.any() else None,
        "gri_by_l1": {f"{r[0]:.4f}": r[4] for r in sweep},
        "gri_emax_low_by_l1": {f"{r[0]:.4f}": r[9] for r in sweep},
        "pf_plane_emax_low_min_max": [float(np.nanmin(pf_low)), float(np.nanmax(pf_low))]
        if len(pf_low)
        else None,
        "gci_by_l1": {f"{r[0]:.4f}": r[6] for r in sweep},
        "seconds": sum(rec["seconds"] for part in results.values() for _, rec in part),
    }
    write_summary(out_dir, summary)
    floor = 1.0 / s.samples
    view_html(out_dir / "view.html", p["mech"], g.points[g.usable], np.maximum(pf_c, floor), "CPM z = 0.08")
    return 0


def run(out_dir: Path, args) -> int:
    """Write the CPM study's figures, CSVs and summary into ``out_dir`` (nothing stored)."""
    return run_without_store(sys.modules[__name__], out_dir, args)
