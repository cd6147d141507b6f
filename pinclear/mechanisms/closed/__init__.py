"""Closed-chain (parallel) mechanisms: loop closures, assembly, error propagation.

Load a closed chain (URDF + ``<stem>.mechanism.toml`` sidecar, or a generated one such
as ``paper_5r`` / ``paper_cpm``) with :func:`load_closed_chain`, close its loops with
:func:`assemble` / :func:`inverse_kinematics`, and build limit states with either
propagation rule of CONVENTIONS section 6 (:mod:`.propagation`).
:class:`ClosedChainMechanism` wraps a chain in the
:class:`~pinclear.mechanisms.protocol.Mechanism` protocol, so every command and index
takes it like a serial arm.
"""

from __future__ import annotations

from .assembly import (
    Assembly,
    assemble,
    closed_positioning_jacobian,
    closure_jacobian,
    closure_residual,
    ee_position,
    inverse_kinematics,
    pinocchio_residuals,
)
from .chain import ClosedChain, Closure, from_pinocchio, load_closed_chain, sidecar_path
from .mechanism import ClosedChainMechanism
from .propagation import (
    PROPAGATION_RULES,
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
    "PROPAGATION_RULES",
    "Assembly",
    "ClosedChain",
    "ClosedChainMechanism",
    "ClosedErrorModel",
    "Closure",
    "PaperRuleLimitState",
    "SingularityInfo",
    "assemble",
    "closed_clearance_joints",
    "closed_limit_state",
    "closed_positioning_jacobian",
    "closure_error_model",
    "closure_jacobian",
    "closure_residual",
    "ee_position",
    "exact_closed_error",
    "from_pinocchio",
    "inverse_kinematics",
    "load_closed_chain",
    "paper_rule_limit_state",
    "pinocchio_residuals",
    "sidecar_path",
    "singularity_info",
]
