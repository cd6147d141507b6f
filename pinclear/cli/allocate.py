"""``pinclear allocate``: per-joint clearance scale factors meeting a reliability target.

Poses from ``--q`` (repeatable, one pose each), ``--points FILE.csv`` (task-space rows
``x,y,z`` solved by inverse kinematics) or ``--study STUDY.toml`` (its ``robot``,
``frame``, ``e_max``... and ``[region]``, as for ``pinclear gri``). Writes
``DIR/allocated.toml`` (a clearance file ``--clearances`` accepts as is) and
``DIR/allocation.json``. ``--scheduler``/``--workers`` evaluate the poses in chunks on
Dask (the Jacobian's shifted points in one batch); see docs/distributed.md.

An allocation that did not converge, is not cheaper than uniform scaling, or whose
verified p_f is over the target is not a result: the command says why in one line,
writes only DIR/allocation.failed.json and exits 3 (an allocated.toml already in DIR is
left as it was).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from ..errors import BadRegionError, InvalidParameterError, OutputError
from ..execution import Execution
from ..mechanisms import load_mechanism
from . import shared
from .common import (
    add_clearance_args,
    add_contact_args,
    add_execution_args,
    add_limits_arg,
    add_output_args,
    clearance_from_study,
    execution_from_args,
    option,
    parse_floats,
    print_json,
    progress_enabled,
    refuse_loaded,
)

__all__ = ["EXIT_NOT_CONVERGED", "add_parser", "check_outputs", "replace_outputs", "run"]

#: Exit status of a search that did not converge or did not beat its baseline.
EXIT_NOT_CONVERGED = 3

EPILOG = """\
example:
  pinclear allocate ur5 --q -0.2,-1.2,1.5,-1.9,-1.57,0 --q 0.3,-1.0,1.2,-1.6,-1.7,0.2 \\
      --target-pf 1e-3 --samples 1024 --out alloc
  pinclear pf ur5 --q -0.2,-1.2,1.5,-1.9,-1.57,0 --clearances alloc/allocated.toml

exit status:
  0  allocated: converged, cheaper than uniform scaling, verified within the target
  2  an error or a bad command line (one line on stderr)
  3  no result: the optimiser did not converge (raise --max-iterations or --samples),
     the cost is not below uniform scaling's, or the verified p_f is over the target;
     DIR/allocation.failed.json says why, DIR/allocated.toml is not written
"""


class _AppendValue(argparse._StoreAction):
    """``append``, as a store action so that ``--q -0.2,...`` is read as a value."""

    def __call__(self, parser, namespace, values, option_string=None):
        setattr(namespace, self.dest, [*(getattr(namespace, self.dest, None) or []), values])


def add_parser(sub) -> None:
    p = shared.command_parser(
        sub,
        "allocate",
        "tolerance allocation: clearance scale factors meeting a p_f or GRI target",
        __doc__,
        EPILOG,
    )
    p.add_argument("robot", nargs="?", default=None, help="robot short name or URDF path (or in --study)")
    p.add_argument("--frame", default=None, help="end-effector frame (default: the robot's)")
    poses = p.add_mutually_exclusive_group(required=True)
    poses.add_argument(
        "--q",
        action=_AppendValue,
        metavar="Q1,Q2,...",
        help="one pose, comma-separated [rad, m]; repeat for more (negative values work: --q -0.2,...)",
    )
    add_limits_arg(p)
    poses.add_argument("--points", type=Path, metavar="FILE.csv", help="CSV rows x,y,z [m] (IK per row)")
    poses.add_argument("--study", type=Path, metavar="STUDY.toml", help="study file with [region]")
    target = p.add_mutually_exclusive_group(required=True)
    target.add_argument("--target-pf", type=float, help="p_f <= P at every pose")
    target.add_argument("--target-gri", type=float, help="GRI <= G over the poses (region weights)")
    p.add_argument("--cost", type=Path, metavar="COST.toml", help="cost weights c_j (default 1 each)")
    p.add_argument(
        "--bounds",
        default=None,
        metavar="LO,HI",
        help="bounds of every scale factor (default 0.05,4: decisions.allocate.DEFAULT_BOUNDS)",
    )
    p.add_argument("--separate", action="store_true", help="separate rotational and translational factors")
    p.add_argument("--samples", type=int, default=2048, help="angle samples per pose (default 2048)")
    p.add_argument("--seed", type=int, default=0, help="seed of the common random numbers (default 0)")
    p.add_argument("--verify-seed", type=int, default=None, help="seed of the verification (default seed+1)")
    p.add_argument(
        "--max-iterations",
        type=int,
        default=None,
        metavar="N",
        help="SLSQP iteration budget (default 200: decisions.allocate.DEFAULT_MAX_ITERATIONS)",
    )
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output directory")
    p.add_argument(
        "--force",
        action="store_true",
        help="replace an earlier result in DIR (only the files pinclear wrote)",
    )
    p.add_argument(
        "--progress", action="store_true", help="progress on stderr even when it is not a terminal"
    )
    p.add_argument("--rule", choices=["closure", "paper"], default=None, help="closed chains only")
    add_clearance_args(p)
    add_contact_args(p)
    add_execution_args(p)
    add_output_args(p)
    p.set_defaults(run=run)


def _configurations(mech, region) -> tuple[np.ndarray, np.ndarray]:
    """Configurations and weights of a region's quadrature (IK where it has only points)."""
    if getattr(region, "space", "task") == "joint":
        quad = region.quadrature(model=mech.model, data=mech.model.createData(), frame=mech.frame)
    else:
        quad = region.quadrature()
    if quad.configurations is not None:
        return quad.configurations, quad.weights
    ik = mech.configurations(quad.points)
    if ik.n_failed:
        raise BadRegionError(ik.failure_message() + "; every pose of an allocation must be reachable")
    return ik.configurations, quad.weights


def check_outputs(out: Path, names, *, force: bool) -> Path:
    """Refuse ``--out`` before any work: a file, a missing parent, or earlier outputs
    (``names`` present, or a manifest) without ``force``."""
    from .._io import MANIFEST

    out = Path(out).expanduser()
    if out.exists() and not out.is_dir():
        raise OutputError(f'--out "{out}" is a file; give a directory (it is created)')
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise OutputError(f'--out "{out}": directory "{parent}" does not exist')
    present = [n for n in (*names, MANIFEST) if (out / n).exists()]
    if present and not force:
        raise OutputError(
            f'--out "{out}" already holds {present[0]}; pass --force to replace the files pinclear '
            "wrote there, or give another directory"
        )
    return out


def replace_outputs(out: Path, command: str, names) -> None:
    """Remove the files an earlier run listed in ``out``'s manifest (only those, and only
    names this command writes), then list ``names`` as this run's."""
    import json

    from .._io import MANIFEST, atomic_path

    manifest = out / MANIFEST
    try:
        old = json.loads(manifest.read_text(encoding="utf-8")).get("files", [])
    except (OSError, ValueError, AttributeError):
        old = []
    for name in old:
        if isinstance(name, str) and Path(name).name == name and name not in names:
            (out / name).unlink(missing_ok=True)
    with atomic_path(manifest) as tmp:
        tmp.write_text(
            json.dumps({"command": command, "files": list(names)}, indent=2) + "\n", encoding="utf-8"
        )


def evaluation_progress(enabled: bool, desc: str):
    """``progress(evaluations, None)``: a tqdm counter of an optimiser's evaluations on stderr."""
    from ..execution.progress import ChunkProgress

    return ChunkProgress(enabled, desc, unit="evaluation")


def _allocate(args, mech, qs, weights, cost, bounds, execution):
    """:func:`~pinclear.decisions.allocate.allocate` with the command's options."""
    from ..decisions.allocate import DEFAULT_MAX_ITERATIONS, allocate

    return allocate(
        mech,
        qs,
        target_pf=args.target_pf,
        target_gri=args.target_gri,
        weights=weights if args.target_gri is not None else None,
        cost=cost,
        bounds=(bounds[0], bounds[1]),
        separate=args.separate,
        n_samples=args.samples,
        seed=args.seed,
        verify_seed=args.verify_seed,
        max_iterations=DEFAULT_MAX_ITERATIONS if args.max_iterations is None else args.max_iterations,
        execution=execution,
    )


def run(args: argparse.Namespace) -> int:
    from ..decisions.allocation import FAILED_JSON, OUTPUT_FILES
    from .gri import load_study, region_from_table

    out = check_outputs(args.out, (*OUTPUT_FILES, FAILED_JSON), force=args.force)
    if args.max_iterations is not None and args.max_iterations < 1:
        raise InvalidParameterError(f"--max-iterations {args.max_iterations} must be an integer >= 1")

    study = load_study(args.study) if args.study else None
    robot = args.robot or (study or {}).get("robot")
    if robot is None:
        raise InvalidParameterError("give a robot (name or URDF path), or robot = ... in --study")
    if args.samples < 64:
        raise InvalidParameterError(f"--samples {args.samples} must be an integer >= 64")
    from ..decisions.allocate import DEFAULT_BOUNDS, load_cost_toml

    bounds = DEFAULT_BOUNDS if args.bounds is None else parse_floats(args.bounds, "--bounds")
    if len(bounds) != 2:
        raise InvalidParameterError(f"--bounds {args.bounds!r} needs two numbers LO,HI")
    spec = clearance_from_study(args, study)
    refuse_loaded(args, spec, "allocate")
    mech = load_mechanism(
        robot,
        frame=args.frame or (study or {}).get("frame"),
        clearance=spec,
        e_max=option(args, "e_max", study),
        component=option(args, "component", study),
        rule=args.rule or (study or {}).get("rule"),
    )
    weights = None
    if args.q:
        qs = np.array(
            [
                mech.pose(parse_floats(q, "--q"), allow_outside_limits=args.allow_outside_limits).q
                for q in args.q
            ]
        )
    elif args.points:
        region = region_from_table({"type": "points", "file": str(args.points)}, source="--points")
        qs, weights = _configurations(mech, region)
    else:
        assert study is not None  # --q, --points or --study is required
        if "region" not in study:
            raise InvalidParameterError(f'study file "{args.study}" has no [region]')
        qs, weights = _configurations(mech, region_from_table(study["region"]))
    names = mech.limit_state_at(qs[0]).clearances.joint_names
    cost = dict(zip(names, load_cost_toml(args.cost, names), strict=True)) if args.cost else None
    from .._lock import output_lock

    progress = evaluation_progress(args.progress or progress_enabled(args), "allocate")
    with output_lock(out, command="allocate"):  # one run per output
        try:
            with execution_from_args(args, desc="pose chunks") as (client, _progress):
                execution = Execution(client=client, progress=progress)
                result = _allocate(args, mech, qs, weights, cost, bounds, execution)
        finally:
            progress.close()
        paths = result.write(out)
        if result.converged:
            replace_outputs(out, "allocate", [p.name for p in paths])
            (out / FAILED_JSON).unlink(missing_ok=True)
    if args.json:
        from .output import result_document

        body = {**result.to_dict(), "files": [str(p) for p in paths]}
        print_json(
            result_document(
                "allocate", body, robot=mech.name, frame=mech.frame_name, clearance=spec.to_dict()
            )
        )
    else:
        _print_summary(mech, qs, result, paths)
    if not result.converged:
        print(f"pinclear allocate: no allocation: {result.failure}; wrote {paths[0]}", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    return 0


def _print_summary(mech, qs, result, paths) -> None:
    ver = result.verification
    poses = f"{len(qs)} pose{'s' if len(qs) != 1 else ''}"
    print(f"pinclear allocate: {mech.name}, {poses}, {result.constraint} <= {result.target:g}")
    for name, s in result.scales.items():
        print(f"  {name:24s} {s if isinstance(s, dict) else f'{s:.4g}'}")
    print(
        f"  cost        {result.cost:.6g} "
        f"(uniform scale {result.uniform.scale:.4g}: {result.uniform.cost:.6g})"
    )
    print(
        f"  max p_f     {result.max_pf:.4g} +/- {result.max_pf_std_error:.2g} (optimiser, seed {result.seed})"
    )
    k = int(np.argmax(ver.p_f))
    print(f"  verified    {ver.p_f[k]:.4g} +/- {ver.std_error[k]:.2g} (exact method, seed {ver.seed})")
    state = (
        "converged, cheaper than uniform, verified" if result.converged else f"NO RESULT: {result.failure}"
    )
    print(f"  verdict     {state} ({result.n_evaluations} evaluations, {result.seconds:.1f} s)")
    print(f"  wrote       {', '.join(str(p) for p in paths)}")
