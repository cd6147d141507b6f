"""Closed-chain (parallel) mechanisms: loop closures, assembly, error propagation.

Load a mechanism (URDF + ``<stem>.mechanism.toml`` sidecar, or the paper's
``paper_5r`` / ``paper_cpm``), close its loops, and build limit states with either
propagation rule of CONVENTIONS section 6 (see :mod:`pinclear.closed.propagation`).

For the CLI (``pinclear pf``), ``--q`` of a closed chain gives the **active joint
values** in actuator order (``mech.active``), [rad] for revolute and [m] for prismatic
actuators; the passive joints are found by closing the loops from the sidecar's
reference configuration (which fixes the working and assembly mode). A full
configuration with ``model.nq`` entries is accepted too and used as the initial guess
of the closure.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..clearance import ClearanceSpec
from ..errors import BadConfigurationError, UnknownFrameError
from .assembly import (
    Assembly,
    assemble,
    closure_jacobian,
    closure_residual,
    ee_position,
    inverse_kinematics,
    pinocchio_residuals,
    positioning_jacobian,
)
from .generators import PAPER_MECHANISMS, paper_5r, paper_cpm, write_paper_files
from .mechanism import ClosedChain, Closure, from_pinocchio, load_mechanism, sidecar_path
from .propagation import (
    RULES,
    ClosedErrorModel,
    PaperRuleLimitState,
    closed_clearance_joints,
    closed_limit_state,
    closure_error_model,
    exact_closed_error,
    paper_rule_limit_state,
)
from .singularity import DEFAULT_SINGULAR_TOL, SingularityInfo, singularity_info

__all__ = [
    "DEFAULT_SINGULAR_TOL",
    "PAPER_MECHANISMS",
    "RULES",
    "Assembly",
    "ClosedChain",
    "ClosedErrorModel",
    "Closure",
    "PaperRuleLimitState",
    "SingularityInfo",
    "assemble",
    "cli_limit_state",
    "closed_clearance_joints",
    "closed_limit_state",
    "closure_error_model",
    "closure_jacobian",
    "closure_residual",
    "ee_position",
    "exact_closed_error",
    "from_pinocchio",
    "inverse_kinematics",
    "is_closed_chain",
    "load_mechanism",
    "paper_5r",
    "paper_cpm",
    "paper_rule_limit_state",
    "pinocchio_residuals",
    "positioning_jacobian",
    "singularity_info",
    "write_paper_files",
]


def is_closed_chain(name_or_path: str | Path) -> bool:
    """Whether ``name_or_path`` names a closed chain (a paper mechanism, or a URDF with
    a ``<stem>.mechanism.toml`` sidecar next to it)."""
    key = str(name_or_path)
    if key in PAPER_MECHANISMS:
        return True
    path = Path(key).expanduser()
    return path.suffix.lower() == ".urdf" and sidecar_path(path).is_file()


def cli_limit_state(
    name_or_path: str | Path,
    *,
    frame: str | None = None,
    q_or_point: Sequence[float] | Mapping | None = None,
    clearance: ClearanceSpec | None = None,
    e_max: float = 1e-3,
    component: str = "translation",
    rule: str = "closure",
    singular_tol: float = DEFAULT_SINGULAR_TOL,
):
    """Limit state of a closed chain for ``pinclear pf``.

    Args:
        name_or_path: ``paper_5r``, ``paper_cpm`` or a URDF with a sidecar.
        frame: End-effector frame (default: the sidecar's ``ee_frame``).
        q_or_point: Active joint values ``(n_a,)`` [rad or m] (``--q``), a full
            configuration ``(nq,)`` used as the closure's initial guess, or a mapping
            ``{"point": [x, y(, z)]}`` for an end-effector task point [m] (inverse
            kinematics). None: the reference configuration.
        clearance: Clearance spec (default: the paper's values).
        e_max: Admissible error [m or rad].
        component: ``"translation"`` or ``"rotation"``.
        rule: ``"closure"`` (default, every method) or ``"paper"`` (``mc`` only).

    Returns:
        ``(limit_state, info)``; ``info`` has ``near_singular`` (bool), ``q`` (assembled
        configuration), ``q_active``, ``ee_position``, ``singularity`` (measures),
        ``rule``, ``mechanism``, ``active_joints`` and ``warnings``.

    Raises:
        ClosedChainError: the configuration cannot be assembled / point out of reach.
        BadConfigurationError: wrong number of values.
    """
    mech = load_mechanism(name_or_path)
    if frame is not None and frame != mech.ee_frame:
        if not mech.model.existFrame(frame):
            raise UnknownFrameError(frame, [f.name for f in mech.model.frames])
        mech = replace(mech, ee_frame=frame)
    data = mech.data()
    if q_or_point is None:
        asm = assemble(mech, mech.q_reference[mech.active_q], data=data)
    elif isinstance(q_or_point, Mapping):
        if "point" not in q_or_point:
            raise BadConfigurationError(f'q_or_point mapping {dict(q_or_point)!r} needs a "point" key')
        asm = inverse_kinematics(mech, q_or_point["point"], data=data)
    else:
        vals = np.asarray(q_or_point, dtype=float).ravel()
        if vals.size == len(mech.active):
            asm = assemble(mech, vals, data=data)
        elif vals.size == mech.model.nq:
            asm = assemble(mech, vals[mech.active_q], data=data, q0=vals)
        else:
            raise BadConfigurationError(
                f"--q for closed chain \"{mech.name}\" takes the {len(mech.active)} active joint "
                f"values {list(mech.active)} [rad or m] (or a full configuration of "
                f"{mech.model.nq}); got {vals.size} values"
            )
    import warnings as _w

    with _w.catch_warnings():
        _w.simplefilter("ignore", RuntimeWarning)
        ls = closed_limit_state(mech, data, asm.q, clearance, e_max=e_max, component=component,
                                rule=rule, singular_tol=singular_tol)
    sing = singularity_info(mech, data, asm.q, tol=singular_tol)
    warn = []
    if sing.near_type2:
        warn.append(
            f"near a type II singularity (sigma ratio {sing.type2:.2e} < {singular_tol:g}): "
            "errors are amplified without bound, p_f approaches 1")
    if sing.near_type1:
        warn.append(f"near a type I singularity (sigma ratio {sing.type1:.2e}): workspace boundary")
    if rule == "paper":
        warn.append('rule "paper" is the coordinate-wise minimum of Eq. 13: only method "mc" applies')
    info = {
        "mechanism": mech.name,
        "rule": rule,
        "active_joints": list(mech.active),
        "q_active": asm.q_active.tolist(),
        "q": asm.q.tolist(),
        "ee_frame": mech.ee_frame,
        "ee_position": ee_position(mech, data, asm.q).tolist(),
        "near_singular": bool(sing.near_type2),
        "singularity": sing.to_dict(),
        "warnings": warn,
    }
    return ls, info
