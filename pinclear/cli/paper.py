"""``pinclear paper 3r|5r|cpm --out DIR``: the paper's studies, figures and CSVs.

Each study lives in :mod:`pinclear.paper.studies` as a module with ``run(out_dir, args)``.
The study writes into a temporary sibling of ``DIR`` that is renamed onto ``DIR`` when it
is complete, so Ctrl-C or a crash leaves the previous complete result or nothing.
"""

from __future__ import annotations

import argparse
import importlib

from .._io import check_output_dir, staged_directory
from ..errors import InvalidParameterError, PinclearError
from ..reliability import METHODS
from .common import add_budget_arg, add_execution_args, float_type, int_type

STUDIES = {"3r": "paper_3r", "5r": "paper_5r", "cpm": "paper_cpm", "readings": "readings"}


def add_parser(sub) -> None:
    p = sub.add_parser(
        "paper",
        help="reproduce the paper's studies (figures, CSV, view.html)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("study", choices=sorted(STUDIES), help="which manipulator study")
    p.add_argument(
        "--out",
        required=True,
        metavar="DIR",
        help="output directory (created; written whole at the end; an existing result needs --force)",
    )
    p.add_argument("--force", action="store_true", help="replace an existing result in --out")
    p.add_argument(
        "--samples",
        type=int_type(1),
        default=None,
        metavar="N",
        help="Monte Carlo samples per pose (a count)",
    )
    p.add_argument("--seed", type=int_type(0), default=0, metavar="S", help="random seed, >= 0 (default 0)")
    p.add_argument("--method", default=None, help="reliability method for p_f (default: study's)")
    p.add_argument("--quick", action="store_true", help="coarse grids, for a fast look")
    p.add_argument("--quiet", action="store_true", help="no progress output on stderr")
    add_budget_arg(p)
    p.add_argument(
        "--clearances", metavar="FILE.toml", default=None, help="clearance spec (TOML); default: the paper's"
    )
    p.add_argument(
        "--cov",
        type=float_type(nonnegative=True),
        default=None,
        help="cov of every clearance parameter (default: the spec's, 1/3)",
    )
    p.add_argument(
        "--e-max", type=float_type(positive=True), default=None, help="admissible error [m] (default 1e-3)"
    )
    p.add_argument(
        "--rule",
        choices=["closure", "paper"],
        default=None,
        help="closed chains (5r, cpm): error propagation rule (default closure)",
    )
    p.add_argument(
        "--model",
        choices=["linear", "nonlinear"],
        default=None,
        help="error model: linear (default) or nonlinear (exact kinematics, Monte Carlo per pose)",
    )
    p.add_argument(
        "--sigma-q",
        type=float_type(nonnegative=True),
        default=None,
        help="closed chains: standard deviation of the actuator errors [m or rad] (default 0)",
    )
    add_execution_args(p)
    p.set_defaults(run=run)


#: Options that are not part of a study's spec (how it runs, not what it computes).
_NOT_SPEC = {"run", "out", "force", "quiet", "command", "memory_budget", "scheduler", "workers"}


def run(args: argparse.Namespace) -> int:
    if args.method is not None and args.method not in METHODS:
        raise InvalidParameterError(
            f'--method "{args.method}" is not a reliability method; valid: {sorted(METHODS)}'
        )
    if getattr(args, "model", None) == "nonlinear" and args.method not in (None, "mc"):
        raise InvalidParameterError(f'--model nonlinear takes --method mc; got "{args.method}"')
    spec = {"command": "paper", **{k: v for k, v in sorted(vars(args).items()) if k not in _NOT_SPEC}}
    out = check_output_dir(args.out, spec, force=args.force)
    name = STUDIES[args.study]
    try:
        mod = importlib.import_module(f"pinclear.paper.studies.{name}")
    except ModuleNotFoundError as exc:
        if exc.name and exc.name.startswith("pinclear"):
            raise PinclearError(f'the "{args.study}" study is not available in this build') from None
        raise
    with staged_directory(out, spec) as tmp:
        status = int(mod.run(tmp, args) or 0)
    return status
