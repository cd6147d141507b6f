"""pinclear: kinematic reliability of manipulators with joint clearances, on Pinocchio.

The question it answers: how likely is this manipulator, with its joint clearances, to
miss its target by more than ``e_max``, at one pose and over its workspace?

Quick start::

    import pinclear
    robot = pinclear.load_robot("paper_3r")            # or "ur5", "panda", a URDF path
    res = pinclear.failure_probability(robot.model, robot.data, [0.3, -1.0, -1.2], "ee")
    print(res.p_f, res.ci95)
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ._lazy import lazy_getattr
from ._version import __version__ as __version__

#: The public API: name -> the module (relative to this package) that defines it. This
#: one list gives ``__all__`` and the lazy attributes (PEP 562): a name is imported on
#: first access, so ``import pinclear`` costs little more than numpy and the CLI loads
#: only what its command needs. Everything else is reachable from its subpackage
#: (``pinclear.errors``, ``pinclear.reliability``, ``pinclear.workspace``, ...).
_EXPORTS: dict[str, str] = {
    # one pose
    "failure_probability": ".api",
    "pf_batch": ".api",
    "estimate": ".reliability",
    "available_methods": ".reliability",
    "ReliabilityResult": ".reliability",
    # mechanisms
    "load_robot": ".mechanisms",
    "load_mechanism": ".mechanisms",
    "is_closed_chain": ".mechanisms",
    "Mechanism": ".mechanisms",
    "Robot": ".mechanisms",
    "SerialMechanism": ".mechanisms.serial",
    "ClosedChainMechanism": ".mechanisms.closed",
    "clearance_limit_state": ".mechanisms.serial",
    "clearance_joints": ".mechanisms.serial",
    "error_map": ".mechanisms.serial",
    "exact_error": ".mechanisms.serial",
    "exact_errors": ".mechanisms.serial",
    "ClearanceLimitState": ".limit_state",
    # clearances
    "ClearanceSpec": ".clearance",
    "JointClearance": ".clearance",
    "load_clearance_toml": ".clearance",
    "parse_clearance_toml": ".clearance",
    # over a workspace, and the decisions built on it
    "workspace_gri": ".workspace",
    "GriResult": ".workspace",
    "Box": ".workspace",
    "PointSet": ".workspace",
    "sweep": ".design",
    "SweepResult": ".design",
    "optimize": ".decisions",
    "allocate": ".decisions",
    "task_reliability": ".decisions",
    "sensitivity": ".decisions",
    # every error pinclear raises is one (the subclasses: pinclear.errors)
    "PinclearError": ".errors",
}

if TYPE_CHECKING:  # what static tools (mypy, the API reference) read; tests check it is _EXPORTS
    from .api import failure_probability, pf_batch
    from .clearance import ClearanceSpec, JointClearance, load_clearance_toml, parse_clearance_toml
    from .decisions import allocate, optimize, sensitivity, task_reliability
    from .design import SweepResult, sweep
    from .errors import PinclearError
    from .limit_state import ClearanceLimitState
    from .mechanisms import Mechanism, Robot, is_closed_chain, load_mechanism, load_robot
    from .mechanisms.closed import ClosedChainMechanism
    from .mechanisms.serial import (
        SerialMechanism,
        clearance_joints,
        clearance_limit_state,
        error_map,
        exact_error,
        exact_errors,
    )
    from .reliability import ReliabilityResult, available_methods, estimate
    from .workspace import Box, GriResult, PointSet, workspace_gri

__all__ = [
    "Box",
    "ClearanceLimitState",
    "ClearanceSpec",
    "ClosedChainMechanism",
    "GriResult",
    "JointClearance",
    "Mechanism",
    "PinclearError",
    "PointSet",
    "ReliabilityResult",
    "Robot",
    "SerialMechanism",
    "SweepResult",
    "__version__",
    "allocate",
    "available_methods",
    "clearance_joints",
    "clearance_limit_state",
    "error_map",
    "estimate",
    "exact_error",
    "exact_errors",
    "failure_probability",
    "is_closed_chain",
    "load_clearance_toml",
    "load_mechanism",
    "load_robot",
    "optimize",
    "parse_clearance_toml",
    "pf_batch",
    "sensitivity",
    "sweep",
    "task_reliability",
    "workspace_gri",
]


__getattr__ = lazy_getattr(__name__, _EXPORTS)


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
