"""``pinclear gri``: GRI and GCI of an arm over a workspace region.

The region comes from the command line (``--box``, ``--sphere``, ``--torus``,
``--paper-torus``, ``--joint-grid``, ``--points``) or from a TOML study file
(``--study``)::

    robot = "paper_3r"          # short name or URDF path
    frame = "ee"
    method = "mc"               # any reliability method
    samples = 100000
    seed = 0
    e_max = 1e-3
    [region]
    type = "torus"              # box | sphere | torus | paper_3r_torus | points | joint_box
    c_w = 0.15
    r_w = 0.025
    theta_w_deg = 180
    phi_start_deg = -90
    n = [3, 8, 12]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .._toml import read_toml_text, tomllib
from ..errors import BadRegionError, InvalidParameterError
from ..mechanisms import load_mechanism
from . import shared
from .common import (
    add_estimate_args,
    add_execution_args,
    clearance_from_study,
    contact_from_args,
    execution_requested,
    int_type,
    option,
    print_json,
    progress_enabled,
    with_loads,
)
from .duration import report_duration
from .gri_store import _gri_options, _run_chunked, _run_staged, check_gri_duration

__all__ = ["add_parser", "load_study", "region_from_table", "run"]


def region_from_table(table: dict, *, source: str = "[region]"):
    """:func:`pinclear.workspace.regions_table.region_from_table` (imported when used)."""
    from ..workspace.regions_table import region_from_table as build

    return build(table, source=source)


STUDY_KEYS = {
    "robot",
    "frame",
    "method",
    "samples",
    "seed",
    "e_max",
    "component",
    "cov",
    "clearances",
    "region",
    "sweep",
    "on_unreachable",
    "rule",
}


def load_study(path: str | Path) -> dict:
    """Read and check the top level of a TOML study file."""
    path = Path(path)
    text = read_toml_text(path, "study", InvalidParameterError)
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InvalidParameterError(f'study file "{path}" is not valid TOML: {exc}') from None
    unknown = sorted(set(doc) - STUDY_KEYS)
    if unknown:
        raise InvalidParameterError(
            f'study file "{path}": unknown key {unknown[0]!r}; valid keys: {sorted(STUDY_KEYS)}'
        )
    types = {
        "robot": str,
        "frame": str,
        "method": str,
        "component": str,
        "rule": str,
        "on_unreachable": str,
        "clearances": str,
        "region": dict,
        "sweep": dict,
        "samples": int,
        "seed": int,
    }
    for key, kind in types.items():
        if key in doc and (not isinstance(doc[key], kind) or isinstance(doc[key], bool)):
            what = {str: "a string", dict: "a table ([" + key + "])", int: "an integer"}[kind]
            raise InvalidParameterError(f'study file "{path}": {key}={doc[key]!r} must be {what}')
    doc["_dir"] = path.parent
    return doc


def add_parser(sub) -> None:
    p = shared.command_parser(
        sub, "gri", "global reliability index (and GCI) over a workspace region", __doc__
    )
    p.add_argument(
        "robot",
        nargs="?",
        default=None,
        metavar="URDF_OR_NAME",
        help="robot name (see `pinclear robots`) or URDF path (or set robot in --study)",
    )
    p.add_argument("--frame", default=None, help="end-effector frame name (default: the robot's)")
    p.add_argument(
        "--study", type=Path, default=None, metavar="FILE.toml", help="TOML study file with a [region] table"
    )
    g = p.add_argument_group("region (one of)")
    g.add_argument(
        "--box",
        metavar="X0,Y0,Z0,X1,Y1,Z1",
        help="task-space box: lower then upper corner [m] (negative values work without '=')",
    )
    g.add_argument("--sphere", metavar="CX,CY,CZ,R", help="ball: centre [m] and radius [m]")
    g.add_argument(
        "--torus",
        metavar="C_W,R_W,THETA_W_DEG[,PHI_START_DEG]",
        help="torus part about base z (paper Eq. 18): distance of the tube centre C_W [m], tube "
        "radius R_W [m], swept angle THETA_W_DEG [deg], start azimuth PHI_START_DEG [deg]",
    )
    g.add_argument(
        "--paper-torus", metavar="A2,D4", help="the 3R torus part of Eq. 18 for link lengths A2, D4 [m]"
    )
    g.add_argument(
        "--joint-grid",
        type=int_type(1),
        metavar="N",
        help="joint-space grid of N points per joint (of the joints between the base and the "
        "frame) within the URDF limits: N**joints poses, sized against the memory budget",
    )
    g.add_argument(
        "--points", type=Path, metavar="FILE.csv", help="CSV rows x,y,z[,weight]: positions [m], weights"
    )
    p.add_argument(
        "--n",
        default=None,
        metavar="N1,N2,N3",
        help="points per axis of the region (counts), e.g. 3,8,12 (default: the study's, else the "
        "region type's own)",
    )
    add_estimate_args(p, shared_by="poses")
    p.add_argument(
        "--rule",
        choices=["closure", "paper"],
        default=None,
        help="closed chains only: error propagation rule (CONVENTIONS 6; default closure)",
    )
    p.add_argument(
        "--skip-unreachable",
        action="store_true",
        help="average over the reachable points instead of failing where inverse kinematics finds no pose "
        "(default: fail, naming the point)",
    )
    p.add_argument("--float64", action="store_true", help="batched Monte Carlo in float64 (default float32)")
    p.add_argument("--arrays", action="store_true", help="with --json: per-point p_f, weights")
    shared.add_study_model_args(p)
    add_execution_args(p, chunk_size=True)
    p.add_argument(
        "--out",
        metavar="DIR",
        default=None,
        help="write gri.json there, built from a results store of the chunks (DIR.partial/ while it "
        "runs: rerunning resumes; the same command on a complete DIR rebuilds it from DIR/store)",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="with --out: recompute everything, replacing a result (or an unfinished run) of another spec",
    )
    p.set_defaults(run=run)


def _cli_region(args):
    from ..workspace.regions_table import parse_numbers

    given = [
        k
        for k in ("box", "sphere", "torus", "paper_torus", "joint_grid", "points")
        if getattr(args, k) is not None
    ]
    if len(given) > 1:
        flags = ["--" + g.replace("_", "-") for g in given]
        raise BadRegionError(f"give one region, not {len(given)}: {flags}")
    if not given:
        return None
    kind = given[0]
    n = {} if args.n is None else {"n": args.n}
    if kind == "box":
        v = parse_numbers(args.box, "--box", 6)
        return region_from_table({"type": "box", "lower": v[:3], "upper": v[3:], **n}, source="--box")
    if kind == "sphere":
        v = parse_numbers(args.sphere, "--sphere", 4)
        return region_from_table({"type": "sphere", "center": v[:3], "radius": v[3], **n}, source="--sphere")
    if kind == "torus":
        v = parse_numbers(args.torus, "--torus")
        if len(v) not in (3, 4):
            raise BadRegionError(f"--torus needs C_W,R_W,THETA_W_DEG[,PHI_START_DEG]; got {args.torus!r}")
        t = {"type": "torus", "c_w": v[0], "r_w": v[1], "theta_w_deg": v[2], **n}
        if len(v) == 4:
            t["phi_start_deg"] = v[3]
        return region_from_table(t, source="--torus")
    if kind == "paper_torus":
        v = parse_numbers(args.paper_torus, "--paper-torus", 2)
        return region_from_table(
            {"type": "paper_3r_torus", "a2": v[0], "d4": v[1], **n}, source="--paper-torus"
        )
    if kind == "joint_grid":
        return region_from_table({"type": "joint_box", "n": args.joint_grid}, source="--joint-grid")
    return region_from_table({"type": "points", "file": str(args.points)}, source="--points")


def settings(args, study: dict | None) -> dict:
    """Merge CLI options over study-file values over defaults."""
    study = study or {}

    def pick(name, default):
        v = getattr(args, name, None)
        return v if v is not None else study.get(name, default)

    out = {
        "robot": args.robot or study.get("robot"),
        "frame": args.frame or study.get("frame"),
        "method": pick("method", "mc"),
        "samples": pick("samples", None),
        "seed": pick("seed", 0),
        "on_unreachable": "skip" if args.skip_unreachable else study.get("on_unreachable", "error"),
    }
    if out["samples"] is not None and out["samples"] < 1:
        raise InvalidParameterError(
            f"samples={out['samples']} (--samples or the study's samples) must be a positive integer"
        )
    if out["seed"] < 0:
        raise InvalidParameterError(
            f"seed={out['seed']} (--seed or the study's seed) must be a non-negative integer"
        )
    return out


def mechanism_from(settings_: dict, args, study: dict | None):
    """``(mechanism, clearance spec)`` the options describe: a serial arm or a closed chain."""
    if not settings_["robot"]:
        raise InvalidParameterError("no robot given: pass ROBOT or set robot in the study file")
    study = study or {}
    spec, load = contact_from_args(args, clearance_from_study(args, study))
    rule = getattr(args, "rule", None) or study.get("rule")
    mech = load_mechanism(
        settings_["robot"],
        frame=settings_["frame"],
        clearance=spec,
        e_max=option(args, "e_max", study),
        component=option(args, "component", study),
        rule=rule,
    )
    return with_loads(mech, load), spec


def _with_model(mech, method: str, model: str):
    """``mech`` under ``--model`` (nonlinear: the exact kinematics, method mc or mc-cv
    per pose)."""
    from ..mechanisms.nonlinear import with_model
    from .common import check_method_for_model

    check_method_for_model(method, model)
    return with_model(mech, model)


def run(args: argparse.Namespace) -> int:

    study = load_study(args.study) if args.study else None
    region = _cli_region(args)
    if region is None:
        if not study or "region" not in study:
            raise BadRegionError(
                "no region given: use --box, --sphere, --torus, --paper-torus, "
                "--joint-grid, --points or a study file with [region]"
            )
        table = dict(study["region"])
        if args.n is not None:  # the command line wins over the study file
            table["n"] = args.n
        region = region_from_table(table)
    s = settings(args, study)
    mech, spec = mechanism_from(s, args, study)
    given = args.method is not None or "method" in (study or {})
    if spec.contact == "loaded" and not given and getattr(args, "model", "linear") == "linear":
        s["method"] = "exact"  # loaded poses share no screw draw: exact on shared angle points
    mech = _with_model(mech, s["method"], getattr(args, "model", "linear"))
    if args.out is not None and spec.contact == "loaded":
        raise InvalidParameterError("--out (a results store) takes the random contact model only; drop --out")
    if args.out is not None:  # the chunks in a results store, gri.json built from it
        result = _run_staged(args, mech, region, s, spec, study)
    else:
        estimated, started = check_gri_duration(args, mech, region, s), time.perf_counter()
        if execution_requested(args):
            result = _run_chunked(args, mech, region, s, spec)
        else:
            result = _run_in_process(args, mech, region, s)
        report_duration(estimated, time.perf_counter() - started, "gri")
    disc = _region_flips(mech, result)
    if args.json:
        from .output import result_document

        body = result.to_dict(arrays=args.arrays)
        doc = result_document("gri", body, robot=mech.name, frame=mech.frame, clearance=spec.to_dict())
        if disc is not None:
            doc["load"] = mech.load.to_dict()
            doc["discontinuities"] = disc.to_dict()
        print_json(doc)
        return 0
    print(_summary(mech, result))
    if disc is not None:
        print(f"  contact flips {len(disc)} between neighbouring points (loaded contact; see --json)")
    for w in result.warnings:
        print(f"warning: {w}")
    return 0


def _g(x, digits: int = 3) -> str:
    """``x`` to ``digits`` significant digits, or ``n/a``."""
    return "n/a" if x is None else f"{x:.{digits}g}"


def _summary(mech, result) -> str:
    """The text report of a GRI result (numbers rounded to what their errors support)."""
    unit = "m" if result.component == "translation" else "rad"
    points = f"{result.n_points} point{'s' if result.n_points != 1 else ''}"
    how = f"{result.method}, {points}"
    if result.n_samples:
        how += f", {result.n_samples} samples per point"
    lines = [
        f"pinclear gri: {mech.name}, frame {mech.frame!r}, region: {result.label}",
        f"  GRI          {_g(result.gri, 4)} +/- {_g(result.std_error, 2)}  ({how}, "
        f"e_max {result.e_max:g} {unit})",
        f"  errors       sampling {_g(result.sampling_std_error, 2)} ({result.sampling_error_kind}), "
        f"quadrature {_g(result.quadrature_error, 2)}",
    ]
    if result.gci is not None:
        lines.append(f"  GCI          {_g(result.gci, 4)}")
    if result.volume is not None:
        ws = result.weight_sum
        lines.append(f"  volume       {_g(result.volume, 4)} m^3 (quadrature weights sum to {_g(ws, 4)} m^3)")
    return "\n".join(lines)


def _region_flips(mech, result):
    """Loaded contact: the contact flips between neighbouring points of the region, else None."""
    from ..loads import LoadedMechanism, region_discontinuities

    if not isinstance(mech, LoadedMechanism) or result.configurations is None or result.points is None:
        return None
    return region_discontinuities(mech, result.configurations, result.points)


def _run_in_process(args, mech, region, s: dict):
    from ..workspace.indices import workspace_gri

    bar = None
    if progress_enabled(args):
        from tqdm import tqdm

        bar = tqdm(desc="gri", unit="sample" if s["method"] == "mc" else "pose", file=sys.stderr)

    def progress(k):
        if bar is not None:
            bar.n = k
            bar.refresh()

    result = workspace_gri(mech, region, progress=progress, **_gri_options(args, s))
    if bar is not None:
        bar.close()
    return result
