"""Argument helpers shared by the subcommands.

The strict value types and the one-line parser live in :mod:`.parsing` and are
re-exported here.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import sys
from pathlib import Path

from .._validate import strict_floats, strict_number
from ..clearance import DEFAULT_COV, ClearanceSpec, load_clearance_toml
from ..errors import InvalidParameterError
from .parsing import OneLineParser, attach_negative_values, float_type, int_type, unrecognized_message

__all__ = [
    "add_robot_args",
    "OneLineParser",
    "add_budget_arg",
    "attach_negative_values",
    "float_type",
    "int_type",
    "unrecognized_message",
    "strict_floats",
    "strict_number",
    "add_clearance_args",
    "add_contact_args",
    "contact_from_args",
    "random_contact_only",
    "refuse_loaded",
    "with_loads",
    "add_execution_args",
    "execution_from_args",
    "open_execution",
    "execution_requested",
    "add_output_args",
    "option",
    "clearance_from_args",
    "clearance_from_study",
    "parse_floats",
    "print_json",
    "progress_enabled",
    "working",
]


def parse_floats(text: str, what: str = "q") -> list[float]:
    """Parse ``"0.3,-1.0,-1.2"`` (commas, or spaces alone) into floats, strictly: an empty
    entry (``"0.3,,-1.2"``) or a non-number is an error (see :func:`strict_floats`)."""
    return strict_floats(text, what)


def add_clearance_args(p: argparse.ArgumentParser) -> None:
    """``--clearances FILE.toml``, ``--cov C``, ``--e-max E``, ``--component``."""
    p.add_argument(
        "--clearances",
        metavar="FILE.toml",
        help="clearance spec (TOML file: radial/axial clearances [m] per joint); default: the paper's values",
    )
    p.add_argument(
        "--cov",
        type=float_type(),
        default=None,
        metavar="C",
        help="coefficient of variation of every clearance parameter, dimensionless >= 0 "
        f"(default {DEFAULT_COV:.4g})",
    )
    p.add_argument(
        "--e-max",
        type=float_type(),
        default=None,
        metavar="E",
        help="admissible end-effector error, > 0 [m] (with --component rotation: [rad]); default 1e-3",
    )
    p.add_argument(
        "--component",
        choices=["translation", "rotation"],
        default=None,
        help="which error is compared with e_max: translation e_T = ||dp_t|| [m] (default) or "
        "rotation ||dp_r|| [rad]",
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


def add_robot_args(p: argparse.ArgumentParser) -> None:
    """The robot (a positional name or URDF path) and ``--frame``."""
    p.add_argument(
        "robot",
        metavar="URDF_OR_NAME",
        help="a .urdf file or a robot name: paper_3r, ur5, panda, paper_5r, ... (list them with "
        "`pinclear robots`)",
    )
    p.add_argument(
        "--frame", help="end-effector frame name (default: the robot's usual one, see `pinclear robots`)"
    )


def add_output_args(p: argparse.ArgumentParser) -> None:
    """``--json`` and ``--quiet``."""
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress output on stderr")


def progress_enabled(args: argparse.Namespace) -> bool:
    """Progress bars only when asked for and stderr is a terminal."""
    return not getattr(args, "quiet", False) and sys.stderr.isatty()


@contextlib.contextmanager
def working(args: argparse.Namespace, desc: str):
    """An elapsed-time line on stderr while a step without its own progress bar runs
    (on a terminal, unless ``--quiet``): ``sensitivity: 12s``. Nothing otherwise."""
    if not progress_enabled(args):
        yield
        return
    import threading

    from tqdm import tqdm

    bar = tqdm(total=None, desc=desc, bar_format="{desc}: {elapsed}", file=sys.stderr, leave=False)
    stop = threading.Event()

    def tick() -> None:
        while not stop.wait(0.5):
            bar.refresh()

    thread = threading.Thread(target=tick, daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()
        bar.close()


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

    import json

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


def check_method_for_model(method: str, model: str) -> None:
    """Refuse ``--method`` where the ``--model``'s limit states do not follow its protocol
    (:func:`pinclear.reliability.methods_for`), naming what would apply."""
    from ..limit_state import LIMIT_STATE_TYPES, check_error_model
    from ..reliability import METHODS, methods_for

    valid = methods_for(LIMIT_STATE_TYPES[check_error_model(model)])
    if method in valid or method not in METHODS:
        return
    others = [m for m, kind in LIMIT_STATE_TYPES.items() if m != model and method in methods_for(kind)]
    raise InvalidParameterError(
        f"--method {method} ({METHODS[method].summary}) does not apply to the {model} error model: "
        + "".join(f"add --model {m}, or " for m in others[:1])
        + f"take a {model} method: {', '.join(valid)}"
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
    import logging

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


@contextlib.contextmanager
def open_execution(args: argparse.Namespace, desc: str = "chunks"):
    """The :class:`~pinclear.execution.Execution` of the execution options (``--scheduler``,
    ``--workers``, ``--chunk-size``, the progress bar), as :func:`execution_from_args`
    opens it; the cluster is closed on exit."""
    from ..execution.execution import Execution

    with execution_from_args(args, desc=desc) as (client, progress):
        yield Execution(client=client, chunk_size=getattr(args, "chunk_size", None), progress=progress)


def add_limits_arg(p: argparse.ArgumentParser) -> None:
    """``--allow-outside-limits``: accept joint values outside the model's position limits."""
    p.add_argument(
        "--allow-outside-limits",
        action="store_true",
        help="accept joint values outside the model's position limits (refused by default: "
        "values are radians, a common slip is degrees)",
    )


def add_budget_arg(p: argparse.ArgumentParser) -> None:
    """``--memory-budget SIZE``: the memory one request may use (see :mod:`pinclear._budget`)."""
    p.add_argument(
        "--memory-budget",
        metavar="SIZE",
        default=None,
        help="memory this run may use, bytes or with k/M/G/T (e.g. 512M, 4G); default: "
        "$PINCLEAR_MEMORY_BUDGET, else half the available memory. Larger grids are refused "
        "before anything is allocated",
    )


def add_estimate_args(p: argparse.ArgumentParser, *, shared_by: str = "poses") -> None:
    """``--method``, ``--samples``, ``--seed`` of the commands that estimate many ``p_f``."""
    from ..reliability import METHODS

    p.add_argument(
        "--method",
        default=None,
        choices=list(METHODS),
        help="reliability method per pose (default mc; mc-cv, with --model nonlinear: the linear "
        "model as a control variate, --samples paired samples per pose)",
    )
    p.add_argument(
        "--samples",
        type=int_type(1),
        default=None,
        metavar="N",
        help="samples per pose, a count (default 100000)",
    )
    p.add_argument(
        "--seed",
        type=int_type(0),
        default=None,
        metavar="S",
        help=f"seed shared by all {shared_by}, >= 0 (default 0)",
    )


def add_contact_args(p: argparse.ArgumentParser) -> None:
    """``--contact random|loaded``, ``--load FILE.toml``, ``--payload MASS@FRAME``."""
    p.add_argument(
        "--contact",
        choices=["random", "loaded"],
        default=None,
        help="clearance contact model: random (the paper's, default) or loaded (directions from "
        "the joint loads, CONVENTIONS 9; gravity on the URDF inertias unless --load says otherwise); "
        "default: the clearance file's contact",
    )
    p.add_argument(
        "--load", metavar="FILE.toml", help="with --contact loaded: the [load] table of this TOML file"
    )
    p.add_argument(
        "--payload",
        metavar="MASS@FRAME",
        help="with --contact loaded: a point payload, e.g. 3@tool0 (kg at a frame)",
    )


def contact_from_args(args: argparse.Namespace, spec: ClearanceSpec):
    """The clearance spec with ``--contact`` applied, and the load spec (None: random contact).

    A clearance file with ``contact = "loaded"`` gives the loaded model (gravity on the URDF
    inertias unless ``--load`` / ``--payload`` say more); ``--load`` and ``--payload`` need it.
    """
    from dataclasses import replace

    contact = getattr(args, "contact", None)
    if contact is not None:
        spec = spec.with_contact(contact)
    load_file, payload = getattr(args, "load", None), getattr(args, "payload", None)
    if spec.contact != "loaded":
        if load_file or payload:
            raise InvalidParameterError("--load and --payload need --contact loaded")
        return spec, None
    from ..loads import LoadSpec, load_load_toml, parse_payload

    load = load_load_toml(load_file) if load_file else LoadSpec()
    if payload:
        load = replace(load, payload=parse_payload(payload))
    return spec, load


def with_loads(mech, load):
    """``mech`` under the loaded contact model (a :class:`~pinclear.loads.LoadedMechanism`,
    which goes where a mechanism goes) when ``load`` is given, else ``mech``."""
    if load is None:
        return mech
    from ..loads import LoadedMechanism

    return LoadedMechanism(mech, load)


def refuse_loaded(args: argparse.Namespace, spec: ClearanceSpec | None, command: str) -> None:
    """One line for a command that computes the random contact model only: refused when
    ``--contact loaded`` (or a clearance file's ``contact = "loaded"``) asks for the loaded
    one (``--load`` / ``--payload`` without it are refused by :func:`contact_from_args`)."""
    _, load = contact_from_args(args, spec or ClearanceSpec())
    if load is not None:
        raise InvalidParameterError(
            f"`pinclear {command}` computes the random contact model only and the clearance contact "
            "is 'loaded'; give --contact random (pf, gri, task and view take the loaded model)"
        )


def random_contact_only(spec: ClearanceSpec, command: str) -> ClearanceSpec:
    """``spec``, refused in one line when its contact is ``"loaded"`` (for a command that
    computes the random contact model only and takes no ``--contact``)."""
    if spec.contact == "loaded":
        raise InvalidParameterError(
            f"`pinclear {command}` computes the random contact model only and the clearance file's "
            'contact is "loaded" (set contact = "random"; pf, gri, task and view take the loaded model)'
        )
    return spec
