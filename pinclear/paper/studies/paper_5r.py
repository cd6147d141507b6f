"""``pinclear paper 5r``: the 5R five-bar study of the paper (Fig. 10-12).

Writes to ``out_dir``: ``workspace.csv`` (grid: usable flag, type I/II measures,
dexterity, p_f under both rules), ``fig10_workspace.png`` (usable workspace, singular
loci, MIW), ``fig11_pf.png`` (p_f over the usable workspace and the MIW),
``fig12_simplex.csv`` / ``fig12_simplex.png`` (GRI and GCI over ``L1 + L2 + L3 = 0.3``:
a surface over every design of a triangular grid of the simplex, edges included, the GRI
by the exact method so that no value is a sampling zero, on a log colour scale),
``summary.json`` and, when the viewer is available, ``view.html``. Every CSV opens with
``#`` lines and every figure with a caption line recording the settings.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

from ...errors import PinclearError
from ...mechanisms.closed.grids import GridSolution, max_inscribed_circle, solve_task_grid
from ...plots.style import (
    BELOW_FLOOR_COLOUR,
    ZERO_COLOUR,
    FigureMeta,
    caption,
    legend_outside,
    pf_map_image,
    pf_scale,
    pyplot,
    resolution_scale,
    zero_floor_legend,
)
from ..mechanisms import paper_5r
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

#: The nominal lengths (L1, L2, L3) [m] of the maps.
NOMINAL = (0.12, 0.10, 0.08)
#: The simplex total L1 + L2 + L3 [m] and the grid step of its designs [m] (full, quick).
TOTAL, STEP, STEP_QUICK = 0.3, 0.3 / 18, 0.03
#: The method of the simplex GRI (no sampling zeros).
SIMPLEX_METHOD = "exact"


def _grid(mech, n):
    reach = mech.parameters["L1"] + mech.parameters["L2"]
    l3 = mech.parameters["L3"]
    half = max(reach - l3, 1e-3)
    xs = np.linspace(-half, half, n)
    ys = np.linspace(0.0, reach, int(round(n * reach / (2 * half))) + 1)
    return xs, ys


def _design(lengths, n, s, method, samples):
    mech = paper_5r(*lengths)
    xs, ys = _grid(mech, n)
    g = solve_task_grid(mech, [xs, ys])
    cx, cy, r = max_inscribed_circle(g.usable, xs, ys, centre_x=0.0)
    inside = g.usable & ((g.points[..., 0] - cx) ** 2 + (g.points[..., 1] - cy) ** 2 <= r * r)
    if not inside.any():
        return mech, g, (cx, cy, r), inside, np.nan, np.nan, np.nan
    pf, se = pf_over(
        mech,
        list(g.q[inside]),
        rule=s.rule,
        samples=samples,
        seed=s.seed,
        method=method,
        clearance=s.clearance,
        e_max=s.e_max,
        model=s.model,
    )
    gri, gse = gri_of(pf, se)
    return mech, g, (cx, cy, r), inside, gri, gse, float(np.nanmean(g.dexterity[inside]))


def _maps_chunk(payload) -> tuple[dict, dict]:
    """The nominal design (a chunk): grid, MIW, p_f over the usable cells under both rules."""
    (s,) = payload
    t0 = time.perf_counter()
    n = 31 if s.quick else 45
    mech, g, miw, inside, gri0, gse0, gci0 = _design(NOMINAL, n, s, s.method, s.samples)
    usable_q = list(g.q[g.usable])
    common = dict(seed=s.seed, clearance=s.clearance, e_max=s.e_max)
    pf_c, _ = pf_over(
        mech, usable_q, rule="closure", samples=s.samples, method=s.method, model=s.model, **common
    )
    pf_p, _ = pf_over(mech, usable_q, rule="paper", samples=s.samples // 4, **common)
    arrays = {f"grid_{k}": getattr(g, k) for k in GridSolution.__dataclass_fields__}
    arrays.update(inside=inside, pf_c=pf_c, pf_p=pf_p, scalars=np.array([*miw, gri0, gse0, gci0], float))
    return arrays, {"seconds": time.perf_counter() - t0}


def _maps(s, arrays: dict, out_dir: Path) -> dict:
    """The nominal design from its stored chunk; writes ``workspace.csv``."""
    g = GridSolution(**{k: arrays[f"grid_{k}"] for k in GridSolution.__dataclass_fields__})
    inside, pf_c, pf_p = arrays["inside"], arrays["pf_c"], arrays["pf_p"]
    cx, cy, r, gri0, gse0, gci0 = (float(v) for v in arrays["scalars"])
    pf_map = np.full(g.usable.shape, np.nan)
    pf_map[g.usable] = pf_c
    pfp_map = np.full(g.usable.shape, np.nan)
    pfp_map[g.usable] = pf_p
    cols = (g.solved, g.usable, inside, g.type1, g.type2, g.dexterity, pf_map, pfp_map)
    rows = [
        [float(g.points[i][0]), float(g.points[i][1])]
        + [float(c[i]) if c.dtype.kind == "f" else int(c[i]) for c in cols]
        for i in np.ndindex(g.usable.shape)
    ]
    write_csv(
        out_dir / "workspace.csv",
        ["x", "y", "solved", "usable", "in_miw", "type1", "type2", "dexterity", "pf_closure", "pf_paper"],
        rows,
        s.meta("paper_5r", rule="closure"),
    )
    return dict(
        mech=paper_5r(*NOMINAL),
        g=g,
        miw=(cx, cy, r),
        inside=inside,
        gri=gri0,
        gse=gse0,
        gci=gci0,
        pf_c=pf_c,
        pf_p=pf_p,
        pf_map=pf_map,
    )


def _fig10(m: dict, meta: FigureMeta, path: Path) -> None:
    plt = pyplot()
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    g, (cx, cy, r) = m["g"], m["miw"]
    xs, ys = g.points[:, 0, 0], g.points[0, :, 1]
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.8), layout="constrained")
    ext = [xs[0], xs[-1], ys[0], ys[-1]]
    ax[0].imshow(g.usable.T, origin="lower", extent=ext, cmap="Greys", alpha=0.35, aspect="equal")
    ax[0].contour(xs, ys, np.where(g.solved, g.type2, np.nan).T, levels=[0.02], colors="r")
    ax[0].contour(xs, ys, np.where(g.solved, g.type1, np.nan).T, levels=[0.02], colors="b")
    ax[0].add_patch(plt.Circle((cx, cy), r, fill=False, color="g", lw=2))
    l3 = NOMINAL[2]
    ax[0].plot([-l3, l3], [0, 0], "ko")
    handles = [
        Patch(color="0.75", label="usable workspace"),
        Line2D([], [], color="r", label="type II locus"),
        Line2D([], [], color="b", label="type I locus"),
        Line2D([], [], color="g", lw=2, label="MIW"),
        Line2D([], [], color="k", marker="o", ls="", label="base joints"),
    ]
    legend_outside(ax[0], handles, [h.get_label() for h in handles], where="above", ncol=3)
    im = ax[1].imshow(np.where(g.usable, g.dexterity, np.nan).T, origin="lower", extent=ext, aspect="equal")
    fig.colorbar(im, ax=ax[1], label="1/kappa(J)")
    ax[1].set_title("local dexterity over the usable workspace", fontsize=10)
    for a in ax:
        a.set_xlabel("x [m]")
        a.set_ylabel("y [m]")
    fig.suptitle(f"5R L1, L2, L3 = {NOMINAL} m: usable workspace and dexterity (paper Fig. 10)", fontsize=11)
    caption(fig, meta)
    save_fig(fig, path)


def _fig11(m: dict, meta: FigureMeta, path: Path) -> None:
    plt = pyplot()
    g = m["g"]
    xs, ys = g.points[:, 0, 0], g.points[0, :, 1]
    ext = [xs[0], xs[-1], ys[0], ys[-1]]
    t2 = np.where(g.solved, g.type2, np.nan)
    scale = pf_scale(m["pf_c"], meta)
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.8), layout="constrained")
    for a, mask, title in ((ax[0], g.usable, "usable workspace"), (ax[1], m["inside"], "MIW")):
        vals = np.where(mask, m["pf_map"], np.nan)
        im = pf_map_image(a, vals, ext, scale)
        a.contour(xs, ys, t2.T, levels=[0.02], colors="r", linewidths=0.8)
        a.set_title(f"p_f over the {title} (red: type II locus)", fontsize=10)
        a.set_xlabel("x [m]")
        a.set_ylabel("y [m]")
    fig.colorbar(im, ax=ax.tolist(), label="p_f", extend="min")
    zero_floor_legend(ax[0], scale, m["pf_c"])
    fig.suptitle(f"5R L1, L2, L3 = {NOMINAL} m: p_f (paper Fig. 11)", fontsize=11)
    caption(fig, meta)
    save_fig(fig, path)


def simplex_designs(step: float, total: float = TOTAL) -> list[tuple[float, float, float]]:
    """Every ``(L1, L2, L3)`` of the triangular grid of ``L1 + L2 + L3 = total`` with step
    ``step`` and every length at least ``step`` (the grid's outer designs are the edges)."""
    k = int(round(total / step))
    return [
        (round(a * step, 6), round(b * step, 6), round((k - a - b) * step, 6))
        for a in range(1, k - 1)
        for b in range(1, k - a)
    ]


def _simplex_design(payload) -> tuple[list, dict | None]:
    """One simplex design's row ``[L1, L2, L3, GRI, GRI_se, GCI, n_points]`` (a chunk).

    A design without a GRI (unassemblable, or no grid cell in its inscribed workspace)
    gives NaNs and ``{"lengths", "reason", "kind"}``: every NaN row is a skipped design.
    """
    lengths, nd, s, method, samples = payload
    try:
        _, _, _, ins, gri, gse, gci = _design(lengths, nd, s, method, samples)
    except PinclearError as exc:  # unassemblable designs are reported, not fatal
        skip = {"lengths": list(lengths), "reason": str(exc), "kind": type(exc).__name__}
        return [*lengths, np.nan, np.nan, np.nan, 0], skip
    if not ins.any():
        reason = f"no cell of the {nd}x{nd} task grid lies in its maximum inscribed workspace circle"
        return [*lengths, np.nan, np.nan, np.nan, 0], {
            "lengths": list(lengths),
            "reason": reason,
            "kind": "EmptyInscribedWorkspace",
        }
    return [*lengths, gri, gse, gci, int(ins.sum())], None


def _simplex_chunk(payload) -> tuple[dict, dict]:
    """:func:`_simplex_design` as a results-store chunk ``(arrays, record)``."""
    t0 = time.perf_counter()
    row, skip = _simplex_design(payload)
    arrays = {"row": np.array(row[:6], float), "n_points": np.array(int(row[6]))}
    return arrays, {"skip": skip, "seconds": time.perf_counter() - t0}


def _simplex_rows(outputs) -> tuple[list, list]:
    """The simplex table and its skipped designs from the stored chunks."""
    sims, skipped = [], []
    for arrays, record in outputs:
        skip = record["skip"]
        if skip is None and not np.isfinite(arrays["row"][3]):  # a NaN row whose chunk gave no reason
            lengths = arrays["row"][:3].tolist()
            skip = {"lengths": lengths, "reason": "no GRI", "kind": "EmptyInscribedWorkspace"}
        if skip is not None:
            skip = dict(skip)
            kind = skip.pop("kind")
            print(
                f"  5R design {tuple(skip['lengths'])}: skipped ({kind}: {skip['reason']})", file=sys.stderr
            )
            skipped.append(skip)
        sims.append([*(float(v) for v in arrays["row"]), int(arrays["n_points"])])
    return sims, skipped


def _simplex_method(s) -> str:
    if s.model == "nonlinear":  # plain MC or the control variate on the exact kinematics
        return s.method or "mc"
    return s.method or SIMPLEX_METHOD


def _simplex_payloads(s, designs) -> list:
    method = _simplex_method(s)
    return [(tuple(d), 11, s, method, max(1000, s.samples // 5)) for d in designs]


def simplex_table(s, designs, *, client=None, progress=None) -> tuple[list, list]:
    """GRI (exact method) and GCI of ``designs``, one chunk per design; skipped designs reported.

    Args:
        s: The run's :class:`~pinclear.paper.studies.common.StudySettings`.
        designs: ``(L1, L2, L3)`` triples.
        client: A ``distributed.Client`` (None: in-process).
        progress: Called with ``(designs done, designs)``.
    """
    outputs = map_designs(_simplex_chunk, _simplex_payloads(s, designs), client=client, progress=progress)
    return _simplex_rows(outputs)


def _maps_pilot(s):
    """``(poses, pilot)`` of the maps: p_f under both rules at the usable cells of a coarse grid."""
    mech = paper_5r(*NOMINAL)
    n = 31 if s.quick else 45
    xs, ys = _grid(mech, n)
    step = max(1, n // 6)
    coarse = solve_task_grid(mech, [xs[::step], ys[::step]])
    qs = list(coarse.q[coarse.usable])
    poses = round(xs.size * ys.size * float(coarse.usable.mean()))
    common = dict(seed=s.seed, clearance=s.clearance, e_max=s.e_max)

    def pilot(p: int, n_samples: int) -> None:
        sub = (qs * p)[:p]
        pf_over(mech, sub, rule="closure", samples=n_samples, method=s.method, model=s.model, **common)
        pf_over(mech, sub, rule="paper", samples=max(1, n_samples // 4), **common)

    return (poses if qs else 0), pilot


def _design_at(payload, n_samples: int) -> None:
    """One simplex design of ``payload`` at ``n_samples`` samples (the pilot's unit)."""
    _simplex_design((*payload[:4], n_samples))


def plan(args) -> StudyPlan:
    """The 5R study's parts: the nominal maps (one chunk), one chunk per simplex design."""
    s = settings_from_args(args, quick_samples=4000, samples=20000)
    poses, maps_pilot = _maps_pilot(s)
    payloads = _simplex_payloads(s, simplex_designs(STEP_QUICK if s.quick else STEP))
    sampling = _simplex_method(s) in ("mc", "is")
    simplex = Part(
        "simplex",
        _simplex_chunk,
        payloads,
        pilot=design_pilot(payloads, _design_at) if sampling else None,
        poses=len(payloads),
        samples=max(1000, s.samples // 5) if sampling else None,
        unit="design",
    )
    maps = Part("maps", _maps_chunk, [(s,)], pilot=maps_pilot, poses=poses, samples=s.samples)
    return StudyPlan(settings=s, parts=(maps, simplex), samples=s.samples)


#: GRIs below this are drawn in one colour: the decades under it mean no practical
#: difference (a design whose MIW fails once in a million is as good as one at 1e-17).
GRI_RESOLUTION = 1e-6


def _e(x: float) -> str:
    """``1e-6`` rather than ``1e-06``."""
    m, e = f"{x:.0e}".split("e")
    return f"{m}e{int(e)}"


def _fig12(arr: np.ndarray, meta: FigureMeta, path: Path) -> None:
    plt = pyplot()
    from matplotlib import colors, tri

    ok = np.isfinite(arr[:, 3]) & (arr[:, 3] > 0)
    scale = resolution_scale(arr[ok, 3], GRI_RESOLUTION, label="GRI", why="no practical difference")
    fig, ax = plt.subplots(1, 2, figsize=(11.5, 5.0), layout="constrained")
    for a, col, lab in ((ax[0], 3, "GRI (MIW)"), (ax[1], 5, "GCI (MIW)")):
        good = ok & np.isfinite(arr[:, col])
        t = tri.Triangulation(arr[good, 0], arr[good, 1])
        if col == 3:  # the log of the clipped GRI, so the surface shades in decades
            z = np.log10(arr[good, col])  # below the floor: the under colour
            norm = colors.Normalize(math.log10(scale.floor), math.log10(scale.top))
        else:
            z = arr[good, col]
            norm = colors.Normalize(np.nanmin(z), np.nanmax(z))
        sc = a.tripcolor(t, z, norm=norm, cmap=scale.cmap(), shading="gouraud")
        a.plot(arr[good, 0], arr[good, 1], "k.", ms=2.5, label=f"design ({int(good.sum())})")
        low = good & (arr[:, 3] < GRI_RESOLUTION)
        if col == 3 and low.any():
            a.plot(
                arr[low, 0],
                arr[low, 1],
                "o",
                mfc=BELOW_FLOOR_COLOUR,
                mec="k",
                mew=0.6,
                ms=6,
                label=f"GRI < {_e(GRI_RESOLUTION)}, one colour ({int(low.sum())})",
            )
        bad = ~np.isfinite(arr[:, 3])
        a.plot(
            arr[bad, 0],
            arr[bad, 1],
            "x",
            color="0.45",
            ms=5,
            label=f"no GRI: not buildable or empty MIW ({int(bad.sum())})",
        )
        zero = arr[:, 3] == 0
        if zero.any():
            a.plot(
                arr[zero, 0], arr[zero, 1], "s", color=ZERO_COLOUR, ms=5, label=f"GRI = 0 ({int(zero.sum())})"
            )
        a.plot([0.0, TOTAL, 0.0, 0.0], [0.0, 0.0, TOTAL, 0.0], color="0.3", lw=0.8)
        if col == 3:
            bar = fig.colorbar(sc, ax=a, label=lab, extend="min" if low.any() else "neither")
            ticks = np.arange(math.ceil(math.log10(scale.floor)), math.floor(math.log10(scale.top)) + 1)
            bar.set_ticks(ticks, labels=[f"1e{int(k)}" for k in ticks])
        else:
            fig.colorbar(sc, ax=a, label=lab)
        a.set_xlabel("L1 [m]")
        a.set_ylabel("L2 [m]  (L3 = 0.3 - L1 - L2)")
        a.set_aspect("equal")
        legend_outside(a, where="above", ncol=2)
    fig.suptitle("5R over the simplex L1 + L2 + L3 = 0.3 m (paper Fig. 12)", fontsize=11)
    span = f"GRI {np.min(arr[ok, 3]):.1e} .. {np.max(arr[ok, 3]):.2g}" if ok.any() else "no GRI"
    caption(
        fig,
        meta,
        extra=f"{span}; colours from {_e(GRI_RESOLUTION)} (below it, pink: no practical difference)",
    )
    save_fig(fig, path)


def _summary(s, m: dict, sims: list, skipped: list, seconds: float) -> dict:
    arr = np.array(sims, dtype=float)
    ok = np.isfinite(arr[:, 3])
    best = arr[ok][int(np.argmin(arr[ok, 3]))] if ok.any() else None
    return {
        "settings": s.record(),
        "lengths": {
            "L1": NOMINAL[0],
            "L2": NOMINAL[1],
            "L3": NOMINAL[2],
            "reading": "L3 = |O A_i| (half the base)",
        },
        "usable_cells": int(m["g"].usable.sum()),
        "miw": dict(zip(("cx", "cy", "r"), m["miw"], strict=True)),
        "gri_miw": m["gri"],
        "gri_miw_se": m["gse"],
        "gci_miw": m["gci"],
        "pf_usable_max_closure": float(np.nanmax(m["pf_c"])) if len(m["pf_c"]) else None,
        "pf_usable_max_paper": float(np.nanmax(m["pf_p"])) if len(m["pf_p"]) else None,
        "corr_log_type2_pf": _corr(m["g"].type2[m["g"].usable], m["pf_c"]),
        "simplex_designs": len(sims),
        "simplex_method": _simplex_method(s),
        "simplex_best_design": None if best is None else {"L": best[:3].tolist(), "gri": best[3]},
        "simplex_gri_zero": int(np.sum(arr[:, 3] == 0)),
        "simplex_skipped": skipped,
        "seconds": seconds,
    }


def build(out_dir: Path, plan_: StudyPlan[StudySettings], results: dict, args) -> int:
    """Write the 5R study's figures, CSVs and summary into ``out_dir`` from its chunks."""
    out_dir = Path(out_dir)
    s = plan_.settings
    m = _maps(s, results["maps"][0][0], out_dir)
    cx, cy, r = m["miw"]
    say(args, f"5R: usable workspace {int(m['g'].usable.sum())} cells; MIW ({cx:.4f}, {cy:.4f}) r {r:.4f} m")
    meta = s.meta("paper_5r", rule="closure")
    _fig10(m, meta, out_dir / "fig10_workspace.png")
    _fig11(m, meta, out_dir / "fig11_pf.png")
    sims, skipped = _simplex_rows(results["simplex"])
    method = _simplex_method(s)
    smeta = s.meta("paper_5r (simplex)", method=method, samples=max(1000, s.samples // 5))
    write_csv(
        out_dir / "fig12_simplex.csv", ["L1", "L2", "L3", "GRI", "GRI_se", "GCI", "n_points"], sims, smeta
    )
    _fig12(np.array(sims, dtype=float), smeta, out_dir / "fig12_simplex.png")
    seconds = sum(rec["seconds"] for part in results.values() for _, rec in part)
    summary = _summary(s, m, sims, skipped, seconds)
    write_summary(out_dir, summary)
    pts3 = np.c_[m["g"].points[m["g"].usable], np.zeros(int(m["g"].usable.sum()))]
    view_html(
        out_dir / "view.html", m["mech"], pts3, np.maximum(m["pf_c"], 1.0 / s.samples), "5R, closure rule"
    )
    say(args, f"5R: {len(skipped)} of {len(sims)} simplex designs skipped (no GRI; listed in summary.json)")
    return 0


def run(out_dir: Path, args) -> int:
    """Write the 5R study's figures, CSVs and summary into ``out_dir`` (nothing stored)."""
    return run_without_store(sys.modules[__name__], out_dir, args)


def _corr(type2, pf):
    ok = np.isfinite(type2) & (pf > 0)
    if ok.sum() < 3:
        return None
    return float(np.corrcoef(np.log(type2[ok]), np.log(pf[ok]))[0, 1])
