"""``pinclear paper 3r|5r|cpm --out DIR``: the paper's studies, figures and CSVs.

Each study lives in :mod:`pinclear.paper.studies` as a module with ``run(out_dir, args)``.
"""

from __future__ import annotations

import argparse
import importlib
from pathlib import Path

from ..errors import InvalidParameterError, PinclearError
from ..reliability import METHODS

STUDIES = {"3r": "paper_3r", "5r": "paper_5r", "cpm": "paper_cpm", "readings": "readings"}


def add_parser(sub) -> None:
    p = sub.add_parser("paper", help="reproduce the paper's studies (figures, CSV, view.html)")
    p.add_argument("study", choices=sorted(STUDIES), help="which manipulator study")
    p.add_argument("--out", required=True, type=Path, help="output directory (created)")
    p.add_argument("--samples", type=int, default=None, help="Monte Carlo samples per pose")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--method", default=None, help="reliability method for p_f (default: study's)")
    p.add_argument("--quick", action="store_true", help="coarse grids, for a fast look")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    if args.samples is not None and args.samples < 1:
        raise InvalidParameterError(f"--samples {args.samples} must be a positive integer")
    if args.method is not None and args.method not in METHODS:
        raise InvalidParameterError(
            f'--method "{args.method}" is not a reliability method; valid: {sorted(METHODS)}'
        )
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
