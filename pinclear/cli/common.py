"""Argument helpers shared by the subcommands."""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import math
import sys
from pathlib import Path

from ..clearance import DEFAULT_COV, ClearanceSpec, load_clearance_toml
from ..errors import BadConfigurationError, InvalidParameterError

__all__ = [
    "add_clearance_args",
    "add_execution_args",
    "execution_from_args",
    "execution_requested",
    "add_output_args",
    "option",
    "clearance_from_args",
    "clearance_from_study",
    "parse_floats",
    "print_json",
    "progress_enabled",
]


def parse_floats(text: str, what: str = "q") -> list[float]:
    """Parse ``"0.3,-1.0,-1.2"`` (commas and/or spaces) into floats."""
    parts = [p for p in text.replace(",", " ").split() if p]
    if not parts:
        raise BadConfigurationError(f"{what}={text!r} is empty; give comma-separated numbers")
    out = []
    for p in parts:
        try:
            v = float(p)
        except ValueError:
            raise BadConfigurationError(
                f"{what} entry {p!r} is not a number; give comma-separated numbers like 0.3,-1.0"
            ) from None
        if not math.isfinite(v):
            raise BadConfigurationError(f"{what} entry {p!r} must be finite")
        out.append(v)
    return out


def add_clearance_args(p: argparse.ArgumentParser) -> None:
    """``--clearances FILE.toml``, ``--cov C``, ``--e-max E``, ``--component``."""
    p.add_argument(
        "--clearances", metavar="FILE.toml", help="clearance spec (TOML); default: the paper's values"
    )
    p.add_argument(
        "--cov",
        type=float,
        default=None,
        help=f"coefficient of variation of every clearance parameter (default {DEFAULT_COV:.4g})",
    )
    p.add_argument(
        "--e-max", type=float, default=None, help="admissible error [m] (rotation: [rad]); default 1e-3"
    )
    p.add_argument(
        "--component",
        choices=["translation", "rotation"],
        default=None,
        help="e_T = ||dp_t|| (default) or ||dp_r||",
    )


#: Defaults of the options that a study file may also set (the command line wins).
OPTION_DEFAULTS = {"e_max": 1e-3, "component": "translation", "rule": "closure"}


def option(args: argparse.Namespace, name: str, study: dict | None = None):
    """An option's value: the command line if given, else the study file, else the default."""
    value = getattr(args, name, None)
    if value is not None:
        return value
    if study and name in study:
        return study[name]
    return OPTION_DEFAULTS[name]


def clearance_from_args(args: argparse.Namespace) -> ClearanceSpec:
    """The clearance spec the arguments describe."""
    spec = load_clearance_toml(args.clearances) if args.clearances else ClearanceSpec()
    if args.cov is not None:
        if not (math.isfinite(args.cov) and args.cov >= 0):
            raise InvalidParameterError(f"--cov {args.cov!r} must be a finite number >= 0")
        spec = spec.with_cov(args.cov)
    return spec


def clearance_from_study(args: argparse.Namespace, study: dict | None) -> ClearanceSpec:
    """The clearance spec of a study run: ``--clearances``/``--cov`` win over the study's
    ``clearances`` (a TOML path relative to the study file) and ``cov``."""
    study = study or {}
    cov = args.cov if args.cov is not None else study.get("cov")
    if cov is not None and (
        isinstance(cov, bool) or not isinstance(cov, (int, float)) or not (math.isfinite(cov) and cov >= 0)
    ):
        raise InvalidParameterError(f"cov={cov!r} must be a finite number >= 0")
    if args.clearances is None and study.get("clearances") is not None:
        name = study["clearances"]
        if not isinstance(name, str):
            raise InvalidParameterError(f"clearances={name!r} in the study must be a file name")
        spec = load_clearance_toml(Path(study.get("_dir", ".")) / name)
    else:
        spec = load_clearance_toml(args.clearances) if args.clearances else ClearanceSpec()
    return spec.with_cov(float(cov)) if cov is not None else spec


def add_output_args(p: argparse.ArgumentParser) -> None:
    """``--json`` and ``--quiet``."""
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--quiet", action="store_true", help="no progress output")


def progress_enabled(args: argparse.Namespace) -> bool:
    """Progress bars only when asked for and stderr is a terminal."""
    return not getattr(args, "quiet", False) and sys.stderr.isatty()


def print_json(obj) -> None:
    """Print ``obj`` as one JSON document (NaN/inf written as null)."""

    def clean(v):
        if isinstance(v, float) and not math.isfinite(v):
            return None
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        return v

    print(json.dumps(clean(obj), indent=2, sort_keys=False, allow_nan=False))


def add_model_arg(p: argparse.ArgumentParser) -> None:
    """``--model linear|nonlinear``: the first-order error model or the exact kinematics."""
    p.add_argument(
        "--model",
        choices=["linear", "nonlinear"],
        default="linear",
        help="error model: linear (first order, every method; default) or nonlinear (exact "
        "kinematics: serial arms compose the clearance displacements, closed chains re-close the "
        "loop per sample; methods mc and, for pf, mc-cv)",
    )


def add_execution_args(p: argparse.ArgumentParser, *, chunk_size: bool = False, out: bool = False) -> None:
    """``--scheduler``, ``--workers`` (and ``--chunk-size``, ``--out`` when asked for).

    See docs/distributed.md; :func:`execution_from_args` reads them.
    """
    g = p.add_argument_group("execution (docs/distributed.md)")
    g.add_argument(
        "--scheduler",
        metavar="tcp://HOST:PORT",
        default=None,
        help='run the chunks on this Dask scheduler (needs pip install "pinclear[dask]")',
    )
    g.add_argument(
        "--workers",
        type=int,
        metavar="N",
        default=None,
        help="start a local Dask cluster of N worker processes for this run",
    )
    if chunk_size:
        g.add_argument(
            "--chunk-size", type=int, metavar="POSES", default=None, help="poses per chunk (default 64)"
        )
    if out:
        g.add_argument(
            "--out",
            type=Path,
            metavar="DIR",
            default=None,
            help="results store: every finished chunk is kept in DIR/store; rerunning resumes",
        )


def execution_requested(args: argparse.Namespace) -> bool:
    """Whether any execution option (``--scheduler``, ``--workers``, ``--chunk-size``, ``--out``) is set."""
    return any(getattr(args, k, None) is not None for k in ("scheduler", "workers", "chunk_size", "out"))


@contextlib.contextmanager
def execution_from_args(args: argparse.Namespace, desc: str = "chunks"):
    """``(client, progress)`` of the execution options; the cluster is closed on exit.

    ``client`` is None in-process; ``progress`` is a
    :class:`~pinclear.execution.ChunkProgress` (silent with ``--quiet`` or no terminal).
    The Dask dashboard address is printed on stderr unless ``--quiet``.
    """
    from ..execution import ChunkProgress, dashboard_address, dask_client

    for name in ("workers", "chunk_size"):
        value = getattr(args, name, None)
        if value is not None and value < 1:
            flag = "--" + name.replace("_", "-")
            raise InvalidParameterError(f"{flag} {value} must be a positive integer")
    # distributed logs its own reconnection attempts; our one-line error says what happened
    logging.getLogger("distributed").setLevel(logging.CRITICAL)
    with dask_client(getattr(args, "scheduler", None), getattr(args, "workers", None)) as client:
        quiet = getattr(args, "quiet", False)
        if client is not None and not quiet:
            link = dashboard_address(client)
            where = f"Dask scheduler {client.scheduler.address}"
            print(f"{where}, dashboard {link}" if link else where, file=sys.stderr)
        progress = ChunkProgress(progress_enabled(args), desc=desc)
        try:
            yield client, progress
        finally:
            progress.close()
