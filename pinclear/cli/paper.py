"""``pinclear paper 3r|5r|cpm --out DIR``: the paper's studies, figures and CSVs.

Each study lives in :mod:`pinclear.paper.studies` as a module with ``run(out_dir, args)``.
"""

from __future__ import annotations

import argparse
import importlib
from pathlib import Path

from ..errors import InvalidParameterError, PinclearError
from ..reliability import METHODS
from .common import add_execution_args

STUDIES = {"3r": "paper_3r", "5r": "paper_5r", "cpm": "paper_cpm"}


def add_parser(sub) -> None:
    p = sub.add_parser("paper", help="reproduce the paper's studies (figures, CSV, view.html)")
    p.add_argument("study", choices=sorted(STUDIES), help="which manipulator study")
    p.add_argument("--out", required=True, type=Path, help="output directory (created)")
    p.add_argument("--samples", type=int, default=None, help="Monte Carlo samples per pose")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--method", default=None, help="reliability method for p_f (default: study's)")
    p.add_argument("--quick", action="store_true", help="coarse grids, for a fast look")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.add_argument(
        "--clearances", metavar="FILE.toml", default=None, help="clearance spec (TOML); default: the paper's"
    )
    p.add_argument(
        "--cov", type=float, default=None, help="cov of every clearance parameter (default: the spec's, 1/3)"
    )
    p.add_argument("--e-max", type=float, default=None, help="admissible error [m] (default 1e-3)")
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
        type=float,
        default=None,
        help="closed chains: standard deviation of the actuator errors [m or rad] (default 0)",
    )
    add_execution_args(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    if args.samples is not None and args.samples < 1:
        raise InvalidParameterError(f"--samples {args.samples} must be a positive integer")
    if args.method is not None and args.method not in METHODS:
        raise InvalidParameterError(
            f'--method "{args.method}" is not a reliability method; valid: {sorted(METHODS)}'
        )
    if getattr(args, "model", None) == "nonlinear" and args.method not in (None, "mc"):
        raise InvalidParameterError(f'--model nonlinear takes --method mc; got "{args.method}"')
    name = STUDIES[args.study]
    try:
        mod = importlib.import_module(f"pinclear.paper.studies.{name}")
    except ModuleNotFoundError as exc:
        if exc.name and exc.name.startswith("pinclear"):
            raise PinclearError(f'the "{args.study}" study is not available in this build') from None
        raise
    try:
        args.out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise PinclearError(f'cannot create output directory "{args.out}": {exc.strerror}') from None
    return int(mod.run(args.out, args) or 0)
