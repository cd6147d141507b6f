"""``pinclear paper readings``: the paper's headline numbers under each reading of its text.

For every combination of readings (:mod:`pinclear.paper.readings`) that is cheap
enough, the quantity the paper reports next to the paper's number:

* 3R: the largest ``p_f`` over the usable workspace (paper: Table 2 spans
  4e-5 .. 0.0934) under ``cov`` x ``xi``; the maximum of Fig. 8's GRI and its ``t``
  (paper: 0.02974 at t = 0.1768 m) under ``cov`` x ``xi`` x Eq. 18 branch, and the
  torus placement at the default cov;
* 5R: the GRI over the MIW on the simplex ``L1 + L2 + L3 = 0.3`` under both base
  readings (paper: low reliability where ``L2 > L1 + L3``, best at ``L3 = 0.15``);
* CPM: the sign of the ``p_f`` trend with chain 3's reach on the ``z = 0.08`` plane
  and of the GRI trend with ``l2 - l1`` under slider clearance x ``sigma_q``
  (paper: p_f up where chain 3 retracts; GRI up for ``l2 > l1``).

Methods: batched Monte Carlo on common random numbers for the 3R (``p_f`` there is
1e-3 .. 1e-1), the exact conditional method for the 5R and CPM (their ``p_f`` at
``e_max = 1 mm`` are 1e-12 .. 1e-4, out of Monte Carlo's reach) and for every
``xi = "independent"`` reading; ``xi = "per_joint"`` has no conditional structure and
uses Monte Carlo. Writes ``summary.json``, ``readings.csv`` and ``readings.md``.
"""

from __future__ import annotations

import csv
import json
import math
import sys
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..._io import atomic_path, write_text_atomic
from ...clearance.spec import XiReading
from ...errors import PinclearError
from ...reliability import estimate
from ...reliability.mc import monte_carlo_batch
from ..readings import (
    COV_READINGS,
    CPM_SIGMA_Q_READINGS,
    CPM_SLIDER_READINGS,
    FIVE_R_BASE_READINGS,
    PAPER_CLAIMS,
    TORUS_BRANCHES,
    XI_READINGS,
    cpm_clearance,
    reading_names,
    reading_spec,
    torus_height,
)
from .common import write_summary
from .staged import Part, StudyPlan, run_without_store

__all__ = ["build", "plan", "run"]

_T_PAPER = 0.1768


def _settings(args) -> dict:
    quick = bool(getattr(args, "quick", False))
    return {
        "quick": quick,
        "seed": int(getattr(args, "seed", 0) or 0),
        "mc_samples": int(getattr(args, "samples", None) or (20_000 if quick else 100_000)),
        "exact_target_cov": 0.2 if quick else 0.1,
        "exact_max_samples": 1024 if quick else 4096,
        "covs": (COV_READINGS[0], COV_READINGS[-1]) if quick else COV_READINGS,
        "grid_3r": 11 if quick else 21,
        "designs_3r": 5 if quick else 13,
        "simplex_step": 0.05,
        "grid_5r": 9 if quick else 13,
        "grid_cpm": 4 if quick else 7,
        "designs_cpm": 3 if quick else 5,
        "quiet": bool(getattr(args, "quiet", False)),
    }


def _say(s: dict, text: str) -> None:
    if not s["quiet"]:
        print(text, file=sys.stderr)


def _pfs(states, s: dict, xi: XiReading) -> tuple[np.ndarray, str, int]:
    """``p_f`` per limit state: exact (independent xi) or batched MC (per_joint)."""
    if xi == "independent":
        opts = {"target_cov": s["exact_target_cov"], "max_samples": s["exact_max_samples"], "seed": s["seed"]}
        res = [estimate(ls, "exact", **opts) for ls in states]
        return np.array([r.p_f for r in res]), "exact", int(sum(r.n_samples for r in res))
    res = monte_carlo_batch(states, n_samples=s["mc_samples"], seed=s["seed"])
    return np.array([r.p_f for r in res]), "mc", s["mc_samples"]


def _mc_pfs(states, s: dict) -> np.ndarray:
    return np.array([r.p_f for r in monte_carlo_batch(states, n_samples=s["mc_samples"], seed=s["seed"])])


def _row(claim, readings, value, paper, method, samples, note="") -> dict:
    return {
        "claim": claim,
        "readings": readings,
        "pinclear": value,
        "paper": paper,
        "method": method,
        "samples": samples,
        "note": note,
    }


# -- 3R ------------------------------------------------------------------------------------
def _three_r_grid(s: dict) -> np.ndarray:
    n = s["grid_3r"]
    t2, t3 = np.meshgrid(np.radians(np.linspace(-90, 45, n)), np.radians(np.linspace(-90, 90, n)))
    return np.column_stack([np.zeros(t2.size), t2.ravel(), t3.ravel()])


def _three_r_workspace(s: dict, cov: float, xi: XiReading) -> list[dict]:
    from ...mechanisms import load_mechanism

    n = s["grid_3r"]
    qs = _three_r_grid(s)
    mech = load_mechanism("paper_3r", clearance=reading_spec(cov, xi))
    pf = _mc_pfs(mech.limit_states(list(qs)), s)
    return [
        _row(
            "3r_pf_max",
            {"cov": cov, "xi": xi},
            float(pf.max()),
            PAPER_CLAIMS["3r_pf_range"]["max"],
            "mc",
            s["mc_samples"],
            f"max over a {n}x{n} joint grid of the usable workspace (theta_1 = 0); "
            f"min {pf.min():.3g} (MC floor {1.0 / s['mc_samples']:.1g})",
        )
    ]


def _fig8_curve(
    s: dict, cov: float, xi: XiReading, branch: str, placement: str
) -> tuple[np.ndarray, np.ndarray]:
    import pinocchio as pin

    from ...mechanisms.serial import SerialMechanism
    from ...workspace.indices import workspace_gri
    from ..family import paper_3r_lengths
    from ..models import paper_3r_urdf
    from ..torus import paper_3r_torus

    t_max = math.sqrt(2.0) * 0.25
    ts = np.unique(np.r_[np.linspace(0.04 * t_max, 0.96 * t_max, s["designs_3r"]), _T_PAPER, 0.1760])
    spec = reading_spec(cov, xi)
    gri = np.full(ts.size, np.nan)
    for k, t in enumerate(ts):
        a2, d4 = paper_3r_lengths(float(t))
        mech = SerialMechanism(pin.buildModelFromXML(paper_3r_urdf(a2, 0.01, d4)), "ee", clearance=spec)
        try:  # a branch may give no valid torus (r_w > c_w) or no reachable point
            z_w = torus_height(a2, d4, placement, reading=branch)
            region = paper_3r_torus(a2, d4, n=(3, 8, 1), reading=branch, z_w=z_w)
            res = workspace_gri(
                mech, region, method="mc", n_samples=s["mc_samples"], seed=s["seed"], on_unreachable="skip"
            )
        except PinclearError:
            continue
        gri[k] = res.gri
    return ts, gri


def _fig8_combos(s: dict) -> list[tuple]:
    combos = [(c, xi, b, "z0") for c in s["covs"] for xi in XI_READINGS for b in TORUS_BRANCHES]
    return combos + [(COV_READINGS[0], "independent", b, "usable-mid") for b in TORUS_BRANCHES]


def _three_r_fig8(s: dict, cov: float, xi: XiReading, branch: str, placement: str) -> list[dict]:
    ts, gri = _fig8_curve(s, cov, xi, branch, placement)
    k = int(np.nanargmax(gri))
    at_paper = float(gri[np.argmin(np.abs(ts - _T_PAPER))])
    return [
        _row(
            "3r_fig8_max",
            {"cov": cov, "xi": xi, "torus_branch": branch, "torus_placement": placement},
            {"gri": float(gri[k]), "t": float(ts[k]), "gri_at_t_0.1768": at_paper},
            PAPER_CLAIMS["3r_fig8_max"],
            "mc",
            s["mc_samples"],
            f"{ts.size} designs incl. t = 0.1760 (a2 < d4) and 0.1768 (a2 > d4 by 4e-5 m)",
        )
    ]


# -- 5R ------------------------------------------------------------------------------------
def _five_r_design(lengths, oa: str, s: dict) -> tuple[float, int]:
    from ...mechanisms.closed.grids import max_inscribed_circle, solve_task_grid
    from ...mechanisms.closed.propagation import closed_limit_state
    from ..mechanisms import paper_5r

    mech = paper_5r(*lengths, oa=oa)
    reach, h = lengths[0] + lengths[1], mech.parameters.get("OA", lengths[2])
    half = max(reach - h, 1e-3)
    n = s["grid_5r"]
    xs = np.linspace(-half, half, n)
    ys = np.linspace(0.0, reach, int(round(n * reach / (2 * half))) + 1)
    g = solve_task_grid(mech, [xs, ys])
    cx, cy, r = max_inscribed_circle(g.usable, xs, ys, centre_x=0.0)
    inside = g.usable & ((g.points[..., 0] - cx) ** 2 + (g.points[..., 1] - cy) ** 2 <= r * r)
    if not inside.any():
        return math.nan, 0
    data = mech.data()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        states = [closed_limit_state(mech, data, q, reading_spec(), rule="closure") for q in g.q[inside]]
    pf, _, _ = _pfs(states, s, "independent")
    return float(pf.mean()), int(inside.sum())


def _five_r(s: dict, oa: str) -> list[dict]:
    step = s["simplex_step"]
    vals = np.arange(step, 0.3, step)
    designs = [(round(a, 6), round(b, 6), round(0.3 - a - b, 6)) for a in vals for b in vals]
    designs = [d for d in designs if 0.0 < d[2] <= 0.15 + 1e-9]
    rows = []
    table = []
    for d in designs:
        try:
            gri, npts = _five_r_design(d, oa, s)
        except PinclearError:
            gri, npts = math.nan, 0
        table.append([*d, gri, npts])
    arr = np.array(table, float)
    ok = np.isfinite(arr[:, 3]) & (arr[:, 4] > 0)
    left = ok & (arr[:, 1] > arr[:, 0] + arr[:, 2])
    best = arr[ok][np.argmin(arr[ok, 3])] if ok.any() else None
    rows.append(
        _row(
            "5r_gri_pattern",
            {"5r_base": oa, "cov": COV_READINGS[0], "xi": "independent"},
            {
                "designs_built": int(ok.sum()),
                "designs": len(designs),
                "median_gri_L2_gt_L1_plus_L3": float(np.median(arr[left, 3])) if left.any() else None,
                "median_gri_other": float(np.median(arr[ok & ~left, 3])) if (ok & ~left).any() else None,
                "best_design": None if best is None else [float(v) for v in best[:3]],
                "best_gri": None if best is None else float(best[3]),
                "table": [[float(v) for v in r] for r in arr],
            },
            PAPER_CLAIMS["5r_gri"],
            "exact",
            f"target_cov {s['exact_target_cov']}",
            "best = lowest GRI (highest global reliability); GRI over the MIW, closure rule",
        )
    )
    return rows


# -- CPM -----------------------------------------------------------------------------------
def _cpm_states(mech, qs, spec, e_max=1e-3):
    from ...mechanisms.closed.propagation import closed_limit_state

    data = mech.data()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return [closed_limit_state(mech, data, q, spec, rule="closure", e_max=e_max) for q in qs]


def _spearman(a, b) -> float | None:
    from scipy.stats import spearmanr

    ok = np.isfinite(a) & np.isfinite(b)
    if ok.sum() < 3 or np.ptp(a[ok]) == 0 or np.ptp(b[ok]) == 0:
        return None
    return float(spearmanr(a[ok], b[ok]).statistic)


def _cpm(s: dict, sliders: str, sigma_q: float) -> list[dict]:
    from ...mechanisms.closed.grids import solve_task_grid
    from ..mechanisms import cpm_home, paper_cpm

    rows = []
    n = s["grid_cpm"]
    axis = np.linspace(0.01, 0.11, n)
    spec = cpm_clearance(reading_spec(sigma_q=sigma_q), sliders)
    mech = paper_cpm()
    g = solve_task_grid(mech, [axis, axis], fixed={2: 0.08})
    # the grid's diagonal and anti-diagonal: chain 3's reach varies along both
    cells = [(i, i) for i in range(n)] + [(i, n - 1 - i) for i in range(n) if 2 * i != n - 1]
    cells = [c for c in cells if g.usable[c]]
    pts = np.array([g.points[c] for c in cells])
    pf, _, _ = _pfs(_cpm_states(mech, [g.q[c] for c in cells], spec), s, "independent")
    reach3 = np.hypot(pts[:, 0], pts[:, 1])
    l1s = np.linspace(0.04, 0.11, s["designs_cpm"])
    gri_list: list[float] = []
    for l1 in l1s:
        l2 = 0.15 - l1
        m = paper_cpm(float(l1), float(l2), float(min(l1, l2) / 8.0))
        dw, h = min(l1, l2) / 4.0, cpm_home(l1, l2)
        # the cuboid's centre (quick) or its 8 corners
        side = [np.array([h[k] + dw / 2]) if s["quick"] else np.array([h[k], h[k] + dw]) for k in range(3)]
        gg = solve_task_grid(m, side)
        p, _, _ = _pfs(_cpm_states(m, gg.q[gg.solved], spec), s, "independent")
        gri_list.append(float(p.mean()) if p.size else math.nan)
    gris = np.array(gri_list)
    rows.append(
        _row(
            "cpm_trends",
            {
                "cpm_sliders": sliders,
                "cpm_sigma_q": sigma_q,
                "cov": COV_READINGS[0],
                "xi": "independent",
            },
            {
                "pf_plane_min_max": [float(pf.min()), float(pf.max())],
                "spearman_pf_vs_chain3_reach": _spearman(pf, reach3),
                "spearman_pf_vs_x": _spearman(pf, pts[:, 0]),
                "gri_by_l1": {f"{a:.4f}": float(b) for a, b in zip(l1s, gris, strict=True)},
                "spearman_gri_vs_l2_minus_l1": _spearman(gris, 0.15 - 2.0 * l1s),
            },
            PAPER_CLAIMS["cpm"],
            "exact",
            f"target_cov {s['exact_target_cov']}",
            "e_max = 1 mm (the paper's); p_f up where chain 3 retracts <=> negative "
            "Spearman with its reach; GRI up for l2 > l1 <=> positive Spearman with l2 - l1",
        )
    )
    return rows


# -- output --------------------------------------------------------------------------------
def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, dict):
        return "; ".join(f"{k}={_fmt(x)}" for k, x in v.items() if k not in ("table", "where"))
    if isinstance(v, list):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    return str(v)


def _write_tables(out_dir: Path, rows: list[dict]) -> None:
    header = ["claim", "readings", "pinclear", "paper", "method", "samples", "note"]
    with atomic_path(out_dir / "readings.csv") as tmp, tmp.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for r in rows:
            w.writerow([_fmt(r[k]) for k in header])
    lines = ["| " + " | ".join(header[:6]) + " |", "|" + "---|" * 6]
    for r in rows:
        lines.append("| " + " | ".join(_fmt(r[k]).replace("|", "/") for k in header[:6]) + " |")
    write_text_atomic(out_dir / "readings.md", "\n".join(lines) + "\n")


#: The parts of the study: name -> function of ``(settings, *combo)`` returning rows.
_PARTS: dict[str, Callable[..., list[dict]]] = {
    "3r_workspace": _three_r_workspace,
    "3r_fig8": _three_r_fig8,
    "5r": _five_r,
    "cpm": _cpm,
}


def _chunk(payload) -> tuple[dict, dict]:
    """One combination of readings of one part (a chunk): its rows, as JSON text."""
    name, s, combo = payload
    t0 = time.perf_counter()
    rows = _PARTS[name](s, *combo)
    return {"rows": np.array(json.dumps(rows, default=float))}, {"seconds": time.perf_counter() - t0}


def _combos(s: dict) -> dict[str, list[tuple]]:
    return {
        "3r_workspace": [(cov, xi) for cov in s["covs"] for xi in XI_READINGS],
        "3r_fig8": _fig8_combos(s),
        "5r": [(oa,) for oa in FIVE_R_BASE_READINGS],
        "cpm": [(sl, sq) for sl in CPM_SLIDER_READINGS for sq in CPM_SIGMA_Q_READINGS],
    }


def _workspace_pilot(s: dict):
    """``pilot(p, n)``: the 3R workspace p_f of ``p`` grid poses at ``n`` samples."""
    from ...mechanisms import load_mechanism

    qs = list(_three_r_grid(s))
    mech = load_mechanism("paper_3r", clearance=reading_spec(COV_READINGS[0], XI_READINGS[0]))
    return lambda p, n: _mc_pfs(mech.limit_states(qs[:p]), {**s, "mc_samples": n})


def _fig8_pilot(s: dict):
    """``(poses per curve, pilot)``: Monte Carlo GRI over the torus of the paper's design."""
    import pinocchio as pin

    from ...mechanisms.serial import SerialMechanism
    from ...workspace.indices import workspace_gri
    from ...workspace.pilot import gri_pilot
    from ..family import paper_3r_lengths
    from ..models import paper_3r_urdf
    from ..torus import paper_3r_torus

    a2, d4 = paper_3r_lengths(_T_PAPER)
    mech = SerialMechanism(pin.buildModelFromXML(paper_3r_urdf(a2, 0.01, d4)), "ee", clearance=reading_spec())
    region = paper_3r_torus(a2, d4, n=(3, 8, 1))

    def run(mechanism, quad, n: int):
        return workspace_gri(mechanism, quad, method="mc", n_samples=n, seed=s["seed"], on_unreachable="skip")

    poses, pilot = gri_pilot(mech, region, run)
    return poses * (s["designs_3r"] + 2), pilot


def plan(args) -> StudyPlan:
    """The readings' parts: one chunk per combination of readings of each part."""
    s = _settings(args)
    combos = _combos(s)
    fig8_poses, fig8_pilot = _fig8_pilot(s)
    n_ws, n_fig8 = len(combos["3r_workspace"]), len(combos["3r_fig8"])
    sampling = {  # (pilot, poses, calls: each draws its samples once for its poses)
        "3r_workspace": (_workspace_pilot(s), s["grid_3r"] ** 2 * n_ws, n_ws),
        "3r_fig8": (fig8_pilot, fig8_poses * n_fig8, n_fig8 * (s["designs_3r"] + 2)),
    }
    parts = []
    for name, cs in combos.items():
        pilot, poses, calls = sampling.get(name, (None, 0, 1))
        parts.append(
            Part(
                name,
                _chunk,
                [(name, s, c) for c in cs],
                pilot=pilot,
                poses=poses,
                samples=s["mc_samples"] if pilot is not None else None,
                unit="pose" if pilot is not None else "reading",
                calls=calls,
            )
        )
    return StudyPlan(settings=s, parts=tuple(parts), samples=s["mc_samples"])


def build(out_dir: Path, plan_: StudyPlan[dict], results: dict, args) -> int:
    """Write the readings' summary and tables into ``out_dir`` from their chunks."""
    s = plan_.settings
    out_dir = Path(out_dir)
    rows: list[dict] = []
    seconds = {}
    for name in _PARTS:
        for arrays, _ in results[name]:
            rows += json.loads(str(arrays["rows"]))
        seconds[name] = float(sum(rec["seconds"] for _, rec in results[name]))
        _say(s, f"readings: {name} computed in {seconds[name]:.1f} s")
    summary = {
        "settings": {k: v for k, v in s.items() if k != "quiet"},
        "readings": reading_names(),
        "paper": PAPER_CLAIMS,
        "rows": rows,
        "clearance_default": reading_spec().to_dict(),
        "e_max": 1e-3,
        "seconds": {**seconds, "total": sum(seconds.values())},
    }
    write_summary(out_dir, summary)
    _write_tables(out_dir, rows)
    return 0


def run(out_dir: Path, args) -> int:
    """Compute every reading's headline numbers and write them into ``out_dir`` (nothing stored)."""
    return run_without_store(sys.modules[__name__], out_dir, args)
