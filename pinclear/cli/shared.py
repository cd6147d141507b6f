"""The parts of a command's parser and set-up that several commands share."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

from .common import (
    add_budget_arg,
    add_clearance_args,
    add_contact_args,
    add_execution_args,
    add_limits_arg,
    add_model_arg,
    add_output_args,
    clearance_from_args,
    contact_from_args,
    option,
    print_json,
)
from .duration import add_yes_arg

__all__ = [
    "add_arm_model_args",
    "add_plot_args",
    "add_run_args",
    "add_study_model_args",
    "arm_mechanism",
    "command_parser",
    "print_result",
]


def command_parser(
    sub, name: str, help: str, doc: str | None, epilog: str | None = None
) -> argparse.ArgumentParser:
    """The sub-command ``name``: ``help`` in the command list, ``doc`` (the command
    module's docstring) as its description and ``epilog`` after the options, kept as written."""
    return sub.add_parser(
        name, help=help, description=doc, epilog=epilog, formatter_class=argparse.RawDescriptionHelpFormatter
    )


def add_arm_model_args(p: argparse.ArgumentParser) -> None:
    """``--allow-outside-limits``, the clearance options and the contact options."""
    add_limits_arg(p)
    add_clearance_args(p)
    add_contact_args(p)


def add_study_model_args(p: argparse.ArgumentParser) -> None:
    """The clearance, contact, error-model, memory-budget, ``--yes`` and output options of
    the commands that read a study (``gri``, ``sweep``)."""
    add_clearance_args(p)
    add_contact_args(p)
    add_model_arg(p)
    add_budget_arg(p)
    add_yes_arg(p)
    add_output_args(p)


def add_plot_args(p: argparse.ArgumentParser, help: str) -> None:
    """``--plot FILE.png`` (described by ``help``) and the ``--force`` that overwrites it."""
    p.add_argument("--plot", type=Path, metavar="FILE.png", help=help)
    p.add_argument("--force", action="store_true", help="overwrite an existing --plot file")


def add_run_args(p: argparse.ArgumentParser, run: Callable[[argparse.Namespace], int]) -> None:
    """``--yes``, the execution and output options, and ``run`` as what the command runs."""
    add_yes_arg(p)
    add_execution_args(p)
    add_output_args(p)
    p.set_defaults(run=run)


def arm_mechanism(args: argparse.Namespace):
    """``(clearance spec, load spec or None, mechanism)`` of ``args.robot`` and ``--frame``
    under the clearance and contact options."""
    from ..mechanisms import load_mechanism

    spec, load = contact_from_args(args, clearance_from_args(args))
    model = {name: option(args, name) for name in ("e_max", "component")}
    mech = load_mechanism(args.robot, frame=args.frame, clearance=spec, **model)
    return spec, load, mech


def print_result(command: str, body: dict, mech, spec) -> None:
    """Print the JSON result document of ``command`` for ``mech`` under ``spec``."""
    from .output import result_document

    print_json(
        result_document(
            command, body, robot=mech.name, frame=getattr(mech, "frame", ""), clearance=spec.to_dict()
        )
    )
