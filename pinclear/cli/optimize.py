"""``pinclear optimize STUDY.toml``: the design that minimises the GRI (see docs/decisions.md).

``--scheduler``/``--workers``: each design's poses are estimated in chunks on Dask (and the
verification and the comparison sweep too); see docs/distributed.md.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from . import shared
from .allocate import EXIT_NOT_CONVERGED, check_outputs, evaluation_progress, replace_outputs
from .common import add_execution_args, execution_from_args, print_json, progress_enabled

__all__ = ["add_parser", "run"]

DESCRIPTION = """\
Optimal design: the link lengths (or URDF joint offsets) that minimise the GRI over a
region, or maximise the GCI under a GRI cap, on common random numbers; the optimum is
re-estimated with the exact method at a fresh seed and, for the paper's 3R family,
compared with a brute-force sweep. STUDY.toml holds e_max, seed, samples, [design]
(family or robot, objective, variables with bounds [m]) and optionally [region]; see
docs/decisions.md and examples/studies/paper_3r_optimize.toml.

With --out DIR: DIR/optimum.json and DIR/convergence.png; a run that did not converge
writes DIR/optimum.failed.json and DIR/convergence.failed.png instead. --json prints the
same document (header: command, robot, frame, clearance; see docs/api/cli.md) and the
files written.
"""

EPILOG = """\
example:
  pinclear optimize examples/studies/paper_3r_optimize.toml --out opt3r
  # t = sqrt(2) a2 of the 3R family with a2 + d4 = 0.25 m: the optimum t [m], its GRI
  # (+/- standard error), the exact re-estimate and the sweep's best design

exit status:
  0  optimum found: converged and better than the starting design
  2  an error or a bad command line (one line on stderr)
  3  no result: the optimiser did not converge (raise --max-iterations) or its optimum
     is not better than the starting design; the outputs are the .failed ones
"""

#: Files a converged run writes, and a failed one.
OUTPUT_FILES = ("optimum.json", "convergence.png")
FAILED_FILES = ("optimum.failed.json", "convergence.failed.png")


def add_parser(sub) -> None:
    p = shared.command_parser(
        sub, "optimize", "optimal design: minimise GRI (or maximise GCI under a GRI cap)", DESCRIPTION, EPILOG
    )
    p.add_argument(
        "study", type=Path, metavar="STUDY.toml", help="TOML study file with [design] (and [region])"
    )
    p.add_argument(
        "--out", type=Path, default=None, metavar="DIR", help="directory for optimum.json and convergence.png"
    )
    p.add_argument(
        "--force", action="store_true", help="replace an earlier result in --out (only pinclear's files)"
    )
    p.add_argument(
        "--no-sweep", action="store_true", help="skip the brute-force sweep comparison (3R family)"
    )
    p.add_argument(
        "--max-iterations",
        type=int,
        default=None,
        metavar="N",
        help="optimiser iteration budget (default 100: decisions.optimize.DEFAULT_MAX_ITERATIONS)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--quiet", action="store_true", help="no progress output on stderr")
    p.add_argument(
        "--progress", action="store_true", help="progress on stderr even when it is not a terminal"
    )
    add_execution_args(p)
    p.set_defaults(run=run)


def _summary(study_path, res) -> str:
    """The result as a few aligned lines."""
    ver = res.verification
    rows = [f"pinclear optimize: {study_path}"]
    for name, value in res.variables.items():
        rows.append(f"  {name:12s}{value:.6g} m")
    rows.append(
        f"  objective   {res.objective:.4g} (start {res.start_objective:.4g}); GRI {res.gri:.4g} "
        f"+/- {res.gri_std_error:.2g}, GCI {res.gci:.4g} (common random numbers)"
    )
    rows.append(
        f"  verified    GRI {ver['gri']:.4g} +/- {ver['gri_std_error']:.2g} (exact, seed {ver['seed']})"
    )
    if res.sweep is not None:
        best = res.sweep["best"]
        rows.append(
            f"  sweep best  t = {best['t']:.4g} m: GRI {best['gri']:.4g} ({len(res.sweep['rows'])} designs)"
        )
    state = "converged" if res.converged else f"NOT CONVERGED: {res.failure}"
    rows.append(
        f"  optimiser   {state} ({res.n_evaluations} evaluations, {res.message}; {res.seconds:.1f} s)"
    )
    return "\n".join(rows)


def _document(study, res) -> dict:
    """The result document: the shared header (:func:`~pinclear.cli.output.result_document`)
    and ``res.to_dict()``. ``robot`` is the study's ``[design] family`` or else its
    ``robot`` (URDF path or name); ``frame`` and ``clearance`` are the optimum's mechanism's."""
    from .output import result_document

    family = study.get("design", {}).get("family")
    robot = str(family if family is not None else study.get("robot", ""))
    frame = res.frame or str(study.get("frame") or "")
    return result_document("optimize", res.to_dict(), robot=robot, frame=frame, clearance=res.clearance)


def run(args: argparse.Namespace) -> int:
    from .._toml import TOMLDecodeError, loads_toml
    from ..errors import InvalidParameterError
    from ..execution import Execution

    out = None if args.out is None else check_outputs(args.out, OUTPUT_FILES + FAILED_FILES, force=args.force)
    if args.max_iterations is not None and args.max_iterations < 1:
        raise InvalidParameterError(f"--max-iterations {args.max_iterations} must be an integer >= 1")
    try:
        study = loads_toml(args.study.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InvalidParameterError(f'study file "{args.study}" cannot be read: {exc.strerror}') from None
    except TOMLDecodeError as exc:
        raise InvalidParameterError(f'study file "{args.study}" is not valid TOML: {exc}') from None
    from ..decisions.optimize import DEFAULT_MAX_ITERATIONS, optimize

    budget = DEFAULT_MAX_ITERATIONS if args.max_iterations is None else args.max_iterations
    import contextlib

    from .._lock import output_lock

    lock = contextlib.nullcontext() if out is None else output_lock(out, command="optimize")
    with lock:  # one run per output
        progress = evaluation_progress(args.progress or progress_enabled(args), "optimize")
        try:
            with execution_from_args(args, desc="pose chunks") as (client, _progress):
                execution = Execution(client=client, progress=progress)
                res = optimize(
                    study, compare_sweep=not args.no_sweep, max_iterations=budget, execution=execution
                )
        finally:
            progress.close()
        doc = _document(study, res)
        written = []
        if out is not None:
            names = OUTPUT_FILES if res.converged else FAILED_FILES
            out.mkdir(parents=True, exist_ok=True)
            from .._io import atomic_path

            with atomic_path(out / names[0]) as tmp:
                tmp.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
            res.plot(out / names[1])
            written = [out / n for n in names]
            if res.converged:
                replace_outputs(out, "optimize", list(names))
                for name in FAILED_FILES:
                    (out / name).unlink(missing_ok=True)
    if args.json:
        print_json({**doc, "files": [str(p) for p in written]})
    else:
        print(_summary(args.study, res))
        if written:
            print(f"  wrote       {', '.join(str(p) for p in written)}")
    if not res.converged:
        where = f"; wrote {written[0]}" if written else ""
        print(f"pinclear optimize: no optimum: {res.failure}{where}", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    return 0
