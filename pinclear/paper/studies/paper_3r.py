"""The paper's 3R study (section 4.1): p_f and dexterity maps, and the Fig. 8 sweep.

Outputs in ``out_dir``:

* ``fig5_pf_map.png``: ``p_f`` over two slices of the usable workspace of the
  nominal arm (``a2 = 0.15, d3 = 0.01, d4 = 0.10`` m): (a) the ``xz`` plane
  ``y = d3`` (joint 1 at 0, a grid over joints 2 and 3), (b) the ``xy`` plane
  ``z = 0`` (a polar grid, inverse kinematics per point);
* ``fig6_dexterity_map.png``: ``1/kappa(J_t)`` on the same slices;
* ``fig8_gri_gci.png`` and ``gri_vs_t.csv`` (``t, a2, d4, gri, gri_std_error, gci``):
  GRI and GCI over the torus part of Eq. 18 along ``a2 + d4 = 0.25 m``,
  ``t = sqrt(2) a2``, under Eq. 18 read ``a2>=d4`` (the default), with the printed
  reading ``a2<=d4`` drawn dashed beside it (``gri_vs_t_printed_branch.csv``,
  :mod:`pinclear.paper.studies.paper_3r_fig8`);
* ``summary.json``: the numbers behind the figures and the reading of the paper's
  torus definition (see :func:`pinclear.workspace.paper_3r_torus_parameters`);
* ``view.html``: the torus-part ``p_f`` cloud of the nominal arm (when
  :mod:`pinclear.viz` is available).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ...design.sweep import sweep
from ...execution import Execution
from ...mechanisms.nonlinear import with_model
from ...mechanisms.serial import SerialMechanism
from ...reliability import METHODS
from ...workspace.indices import gri as gri_of_states
from ...workspace.indices import local_dexterity, workspace_gri
from ..family import paper_3r_family, paper_3r_lengths
from ..models import paper_3r_urdf
from ..torus import paper_3r_torus
from .common import settings_from_args, write_summary
from .paper_3r_fig8 import (
    BRANCH_LABELS,
    DEFAULT_BRANCH,
    PRINTED_BRANCH,
    BranchFamily,
    PrintedCurve,
    inside_shell,
    printed_ts,
    write_sweep,
)
from .staged import Part, StudyPlan, run_without_store

__all__ = ["NOMINAL", "build", "plan", "run"]

#: Methods that take a sample count per pose (mc-cv: its paired samples).
COUNTED = tuple(name for name, info in METHODS.items() if info.counts)
#: The paper's nominal lengths [m].
NOMINAL = {"a2": 0.15, "d3": 0.01, "d4": 0.10}


def _settings(args) -> dict:
    st = settings_from_args(args, quick_samples=20_000, samples=100_000)
    quick = st.quick
    method = st.method or "mc"  # the nonlinear model: plain MC or the control variate
    return {
        "study": st,
        "quick": quick,
        "samples": st.samples,
        "seed": st.seed,
        "method": method,
        "grid_xz": 21 if quick else 45,
        "grid_xy": (12, 24) if quick else (28, 56),
        "designs": 11 if quick else 35,
        "region_n": (2, 6, 8) if quick else (3, 8, 16),
        "quiet": bool(getattr(args, "quiet", False)),
    }


def _pf(mech, qs, s) -> np.ndarray:
    res = gri_of_states(
        [mech.limit_state_at(q) for q in qs],
        np.ones(len(qs)),
        method=s["method"],
        n_samples=s["samples"] if s["method"] in COUNTED else None,
        seed=s["seed"],
    )
    return res.p_f


def _grid_triangles(n1: int, n2: int) -> np.ndarray:
    idx = np.arange(n1 * n2).reshape(n1, n2)
    a, b = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()
    c, d = idx[:-1, 1:].ravel(), idx[1:, 1:].ravel()
    return np.vstack([np.column_stack([a, b, d]), np.column_stack([a, d, c])])


def _slices(mech, s) -> dict:
    model = mech.model
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    # (a) xz plane at y = d3: joint 1 at 0, grid over joints 2 and 3
    n = s["grid_xz"]
    t2 = np.linspace(lo[1], hi[1], n)
    t3 = np.linspace(lo[2], hi[2], n)
    g2, g3 = np.meshgrid(t2, t3, indexing="ij")
    qa = np.column_stack([np.zeros(g2.size), g2.ravel(), g3.ravel()])
    pa = np.array([mech.position(q) for q in qa])
    pf_a = _pf(mech, qa, s)
    dex_a = np.array([local_dexterity(mech.positioning_jacobian(q)) for q in qa])
    # (b) xy plane at z = 0: polar grid over the reach, IK per point
    a2, d3, d4 = NOMINAL["a2"], NOMINAL["d3"], NOMINAL["d4"]
    r_in = math.sqrt((a2 - d4) ** 2 + d3**2) + 1e-4
    r_out = math.sqrt((a2 + d4) ** 2 + d3**2) - 1e-4
    nr, nphi = s["grid_xy"]
    rr, pp = np.meshgrid(
        np.linspace(r_in, r_out, nr), np.radians(np.linspace(-100.0, 95.0, nphi)), indexing="ij"
    )
    pts = np.column_stack(
        [rr.ravel() * np.cos(pp.ravel()), rr.ravel() * np.sin(pp.ravel()), np.zeros(rr.size)]
    )
    ik = mech.configurations(pts)
    pf_b = np.full(len(pts), np.nan)
    dex_b = np.full(len(pts), np.nan)
    if ik.success.any():
        qs = ik.configurations[ik.success]
        pf_b[ik.success] = _pf(mech, qs, s)
        dex_b[ik.success] = [local_dexterity(mech.positioning_jacobian(q)) for q in qs]
    return {
        "a": {
            "x": pa[:, 0],
            "y": pa[:, 2],
            "pf": pf_a,
            "dex": dex_a,
            "triangles": _grid_triangles(n, n),
            "q": qa,
        },
        "b": {
            "x": pts[:, 0],
            "y": pts[:, 1],
            "pf": pf_b,
            "dex": dex_b,
            "triangles": _grid_triangles(nr, nphi),
            "unreachable": int(ik.n_failed),
        },
    }


def _border_trend(sl: dict) -> dict:
    """Mean p_f in the outer and inner thirds of the reach (does it rise outward?)."""
    out = {}
    for key in ("a", "b"):
        x, y, pf = sl[key]["x"], sl[key]["y"], sl[key]["pf"]
        r = np.hypot(x, y)
        ok = np.isfinite(pf)
        lo, hi = np.quantile(r[ok], [1 / 3, 2 / 3])
        out[key] = {
            "mean_pf_inner_third": float(np.mean(pf[ok & (r <= lo)])),
            "mean_pf_outer_third": float(np.mean(pf[ok & (r >= hi)])),
        }
    return out


def _mechanism(st):
    model = pin.buildModelFromXML(paper_3r_urdf(NOMINAL["a2"], NOMINAL["d3"], NOMINAL["d4"]))
    mech = SerialMechanism(model, "ee", name="paper_3r", clearance=st.clearance, e_max=st.e_max)
    return model, with_model(mech, st.model)


def _maps_chunk(payload) -> tuple[dict, dict]:
    """The two slices' p_f and dexterity (a chunk)."""
    (s,) = payload
    t0 = time.perf_counter()
    _, mech = _mechanism(s["study"])
    sl = _slices(mech, s)
    arrays = {f"{k}_{name}": v for k in ("a", "b") for name, v in sl[k].items() if name != "unreachable"}
    arrays["b_unreachable"] = np.array(sl["b"]["unreachable"])
    return arrays, {"seconds": time.perf_counter() - t0}


def _slices_from(arrays: dict) -> dict:
    sl = {k: {name[2:]: v for name, v in arrays.items() if name.startswith(k + "_")} for k in ("a", "b")}
    sl["b"]["unreachable"] = int(sl["b"]["unreachable"])
    return sl


def _maps(sl: dict, s, out_dir: Path) -> None:
    """Fig. 5 and 6: p_f and dexterity over the two slices."""
    from ...plots import plot_slice_maps

    common = {
        "a": {"xlabel": "x [m]", "ylabel": "z [m]", "title": "(a) plane y = d3"},
        "b": {"xlabel": "x [m]", "ylabel": "y [m]", "title": "(b) plane z = 0"},
    }
    meta = s["study"].meta("paper_3r", method=s["method"], rule=None)
    for fname, key, label, log in (
        ("fig5_pf_map.png", "pf", "p_f", True),
        ("fig6_dexterity_map.png", "dex", "1/kappa(J)", False),
    ):
        panels = [
            dict(x=sl[k]["x"], y=sl[k]["y"], values=sl[k][key], triangles=sl[k]["triangles"], **common[k])
            for k in ("a", "b")
        ]
        plot_slice_maps(
            out_dir / fname,
            panels,
            label=label,
            log=log,
            title=f"3R a2={NOMINAL['a2']}, d3={NOMINAL['d3']}, d4={NOMINAL['d4']} m: "
            f"{label} over the usable workspace",
            meta=meta,
        )


def _family(s, reading: str = DEFAULT_BRANCH):
    st = s["study"]
    base = paper_3r_family(region_n=s["region_n"], clearance=st.clearance, e_max=st.e_max)
    if reading != DEFAULT_BRANCH:
        base = BranchFamily(base, reading, tuple(s["region_n"]))
    if st.model == "linear":
        return base
    return _NonlinearFamily(base, st.model)


@dataclass(frozen=True)
class _NonlinearFamily:
    """A design family whose mechanisms use the exact error model."""

    base: Callable[[float], tuple]
    model: str

    def __call__(self, t: float):
        mech, region, lengths = self.base(t)
        return with_model(mech, self.model), region, lengths


def _ts(s) -> np.ndarray:
    t_max = math.sqrt(2.0) * 0.25
    return np.linspace(0.02 * t_max, 0.98 * t_max, s["designs"])


def _gri_options(s) -> dict:
    return dict(
        method=s["method"], n_samples=s["samples"] if s["method"] in COUNTED else None, seed=s["seed"]
    )


@dataclass(frozen=True)
class _SweepPart:
    """Fig. 8's designs through :func:`pinclear.design.sweep` (its results store under ``store``)."""

    s: dict

    def __call__(self, store, client, progress, spec=None):
        opts = _gri_options(self.s)
        if store is None and client is None:
            return sweep("t", _ts(self.s), _family(self.s), **opts)
        paper = {"paper": spec} if spec is not None else None
        execution = Execution(client=client, store=store, store_spec=paper)
        return sweep("t", _ts(self.s), _family(self.s), progress=progress, execution=execution, **opts)


def _printed_chunk(payload) -> tuple[dict, dict]:
    """One Fig. 8 design under the printed branch of Eq. 18 (a chunk): its row of
    :data:`PRINTED_COLUMNS`, NaN where the torus part is not a torus (``r_w > c_w``) or
    none of its points is reachable (the tube leaves the shell for ``a2 < 0.625 d4``)."""
    from ...errors import PinclearError

    s, t = payload
    t0 = time.perf_counter()
    a2, d4 = paper_3r_lengths(float(t))
    row = [float(t), a2, d4, math.nan, math.nan, math.nan, 0.0, 0.0]
    why = None
    try:
        mech, region, _ = _family(s, PRINTED_BRANCH)(float(t))
        quad, outside = inside_shell(region.quadrature(), a2, d4, NOMINAL["d3"])
        res = workspace_gri(mech, quad, on_unreachable="skip", **_gri_options(s))
        se = math.nan if res.std_error is None else res.std_error
        gci = math.nan if res.gci is None else res.gci
        row[3:] = [res.gri, se, gci, len(res.p_f), res.n_unreachable + outside]
    except PinclearError as exc:
        why = f"{type(exc).__name__}: {exc}"
    return {"row": np.array(row, float)}, {"seconds": time.perf_counter() - t0, "skipped": why}


def _nominal_region(s):
    return paper_3r_torus(NOMINAL["a2"], NOMINAL["d4"], n=s["region_n"])


def _nominal_chunk(payload) -> tuple[dict, dict]:
    """The nominal arm's GRI over the torus part of Eq. 18 (a chunk)."""
    from ...design.sweep import gri_result_record

    (s,) = payload
    _, mech = _mechanism(s["study"])
    return gri_result_record(workspace_gri(mech, _nominal_region(s), **_gri_options(s)))


def _gri_pilot(s, mech, region):
    """``(poses, pilot)`` of ``workspace_gri`` over a few of the region's poses."""
    from ...workspace.pilot import gri_pilot

    opts = {**_gri_options(s), "on_unreachable": "skip", "with_gci": False}

    def run(mechanism, quad, n: int):
        return workspace_gri(mechanism, quad, **{**opts, "n_samples": n})

    return gri_pilot(mech, region, run)


def _maps_pilot(s, mech):
    """``(poses, pilot)`` of the maps: p_f at the (a) slice's first poses."""
    model = mech.model
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    qs = [np.array([0.0, lo[1] + (hi[1] - lo[1]) * k / 7, lo[2] + (hi[2] - lo[2]) * k / 7]) for k in range(8)]
    poses = s["grid_xz"] ** 2 + s["grid_xy"][0] * s["grid_xy"][1]

    def pilot(p: int, n: int) -> None:
        _pf(mech, (qs * p)[:p], {**s, "samples": n})

    return poses, pilot


def plan(args) -> StudyPlan:
    """The 3R study's parts: the maps (one chunk), Fig. 8's sweep (one chunk per design), the
    nominal torus (one chunk)."""
    s = _settings(args)
    _, mech = _mechanism(s["study"])
    samples = s["samples"] if s["method"] in COUNTED else None
    fam_mech, fam_region, _ = _family(s)(float(_ts(s)[0]))
    sweep_poses, sweep_pilot = _gri_pilot(s, fam_mech, fam_region)
    nominal_poses, nominal_pilot = _gri_pilot(s, mech, _nominal_region(s))
    maps_poses, maps_pilot = _maps_pilot(s, mech)
    parts = (
        Part("maps", _maps_chunk, [(s,)], pilot=maps_pilot, poses=maps_poses, samples=samples or 0, calls=2),
        Part(
            "sweep",
            None,
            list(_ts(s)),
            pilot=sweep_pilot,
            poses=sweep_poses * s["designs"],
            samples=samples or 0,
            sweep=_SweepPart(s),
            calls=s["designs"],
        ),
        Part(
            "sweep_printed_branch",
            _printed_chunk,
            [(s, float(t)) for t in printed_ts(_ts(s))],
            pilot=sweep_pilot,
            poses=sweep_poses * len(printed_ts(_ts(s))),
            samples=samples or 0,
            calls=len(printed_ts(_ts(s))),
        ),
        Part(
            "nominal", _nominal_chunk, [(s,)], pilot=nominal_pilot, poses=nominal_poses, samples=samples or 0
        ),
    )
    return StudyPlan(settings=s, parts=parts, samples=s["samples"])


def _sweep_summary(ts, swept) -> dict:
    from scipy.stats import spearmanr

    gri_v, gci_v = swept.gri, swept.gci
    return {
        "t_at_max_gri": float(ts[int(np.argmax(gri_v))]),
        "max_gri": float(gri_v.max()),
        "t_at_min_gri": float(ts[int(np.argmin(gri_v))]),
        "min_gri": float(gri_v.min()),
        "t_at_max_gci": float(ts[int(np.nanargmax(gci_v))]),
        "max_gci": float(np.nanmax(gci_v)),
        "spearman_gri_gci": float(spearmanr(gri_v, gci_v).statistic) if ts.size > 2 else float("nan"),
        "seconds": float(sum(r.seconds for r in swept.results)),
        "paper": {"max_gri": 0.02974, "t_at_max_gri": 0.1768},
    }


def _view(out_dir: Path, model, nominal) -> None:
    try:
        from ...viz import write_cloud_html
    except ImportError:
        return
    try:
        write_cloud_html(
            out_dir / "view.html",
            model,
            nominal.points,
            nominal.p_f,
            robot_name="paper_3r",
            log_scale=True,
            label="p_f",
            title_extra=f"torus part of Eq. 18, GRI = {nominal.gri:.3g}",
        )
    except ImportError:
        pass


def build(out_dir: Path, plan_: StudyPlan[dict], results: dict, args) -> int:
    """Write the 3R study's figures, CSV and summary into ``out_dir`` from its chunks."""
    from ...design.sweep import gri_result_from_record

    s = plan_.settings
    out_dir = Path(out_dir)
    say = (lambda *a: None) if s["quiet"] else (lambda *a: print(*a, file=sys.stderr))
    model, _ = _mechanism(s["study"])
    (maps_arrays, maps_record), swept = results["maps"][0], results["sweep"]
    printed = PrintedCurve.of(results["sweep_printed_branch"])
    sl = _slices_from(maps_arrays)
    _maps(sl, s, out_dir)
    ts = _ts(s)
    write_sweep(s, swept, printed, out_dir)
    nominal = gri_result_from_record(*results["nominal"][0])
    summary = {
        "settings": {
            **s["study"].record(),
            "method": s["method"],
            "grids": {k: s[k] for k in ("grid_xz", "grid_xy", "designs", "region_n")},
        },
        "torus_reading": (
            "if a2 >= d4: r_w = d4/4, c_w = a2; else r_w = a2/4, c_w = d4 + a2/2; "
            "axis base z, tube centred in z = 0, theta_w = 180 deg "
            "(azimuth -90..90 deg)"
        ),
        "maps": {"pf_trend": _border_trend(sl), "xy_slice_unreachable_points": sl["b"]["unreachable"]},
        "sweep": {"torus_branch": DEFAULT_BRANCH, **_sweep_summary(ts, swept)},
        "sweep_printed_branch": printed.summary(),
        "figure8_curves": {
            "solid": BRANCH_LABELS[DEFAULT_BRANCH],
            "dashed": BRANCH_LABELS[PRINTED_BRANCH],
        },
        "nominal_torus": nominal.to_dict(),
        "seconds": maps_record["seconds"]
        + sum(r.seconds for r in swept.results)
        + printed.seconds
        + nominal.seconds,
    }
    _view(out_dir, model, nominal)
    write_summary(out_dir, summary)
    sw = summary["sweep"]
    say(
        f"GRI max {sw['max_gri']:.4g} at t = {sw['t_at_max_gri']:.4g} m, min {sw['min_gri']:.3g} at "
        f"t = {sw['t_at_min_gri']:.4g} m; GCI max {sw['max_gci']:.3g} at t = "
        f"{sw['t_at_max_gci']:.4g} m; Spearman(GRI, GCI) = {sw['spearman_gri_gci']:.3f} "
        f"(paper: GRI max 0.02974 at t = 0.1768 m)"
    )
    sp = summary["sweep_printed_branch"]
    say(f"Eq. 18 read a2<=d4 (as printed): GRI max {sp['max_gri']:.4g} at t = {sp['t_at_max_gri']:.4g} m")
    return 0


def run(out_dir: Path, args) -> int:
    """Write the 3R study's figures, CSV and summary into ``out_dir`` (nothing stored)."""
    return run_without_store(sys.modules[__name__], out_dir, args)
