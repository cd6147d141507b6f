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

from importlib.metadata import PackageNotFoundError, version

from .api import failure_probability, pf_batch
from .clearance import (
    DEFAULT_COV,
    ClearanceSpec,
    JointClearance,
    ResolvedClearances,
    load_clearance_toml,
    parse_clearance_toml,
)
from .design import SweepResult, sweep
from .errors import (
    BadConfigurationError,
    BadRegionError,
    ClearanceSpecError,
    ClosedChainError,
    InvalidParameterError,
    MechanismError,
    NotSerialError,
    OutputError,
    PinclearError,
    ReliabilityError,
    UnknownFrameError,
    UnknownJointError,
    UnknownRobotError,
    UnsupportedJointError,
    UrdfError,
    VisualizationError,
)
from .limit_state import ClearanceLimitState, LinearErrorModel
from .mechanisms import Mechanism, Robot, is_closed_chain, load_mechanism, load_robot
from .mechanisms.closed import ClosedChainMechanism
from .mechanisms.dh import DHRow, dh_urdf
from .mechanisms.serial import (
    SerialMechanism,
    clearance_joints,
    clearance_limit_state,
    error_map,
    exact_error,
    exact_errors,
    serial_error_model,
)
from .reliability import DesignPoint, Diagnostics, ReliabilityResult, available_methods, estimate
from .reliability.mc import monte_carlo, monte_carlo_batch
from .workspace import (
    Box,
    GriResult,
    JointBox,
    PointSet,
    Sphere,
    TorusPart,
    Trajectory,
    gci,
    gri,
    local_dexterity,
    workspace_gri,
)

try:
    __version__ = version("pinclear")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+source"

__all__ = [
    "BadConfigurationError",
    "BadRegionError",
    "Box",
    "ClearanceLimitState",
    "ClearanceSpec",
    "ClearanceSpecError",
    "ClosedChainError",
    "ClosedChainMechanism",
    "DEFAULT_COV",
    "DHRow",
    "DesignPoint",
    "Diagnostics",
    "GriResult",
    "InvalidParameterError",
    "JointBox",
    "JointClearance",
    "LinearErrorModel",
    "Mechanism",
    "MechanismError",
    "NotSerialError",
    "OutputError",
    "PinclearError",
    "PointSet",
    "ReliabilityError",
    "ReliabilityResult",
    "ResolvedClearances",
    "Robot",
    "SerialMechanism",
    "Sphere",
    "SweepResult",
    "TorusPart",
    "Trajectory",
    "UnknownFrameError",
    "UnknownJointError",
    "UnknownRobotError",
    "UnsupportedJointError",
    "UrdfError",
    "VisualizationError",
    "__version__",
    "available_methods",
    "clearance_joints",
    "clearance_limit_state",
    "dh_urdf",
    "error_map",
    "estimate",
    "exact_error",
    "exact_errors",
    "failure_probability",
    "gci",
    "gri",
    "is_closed_chain",
    "load_clearance_toml",
    "load_mechanism",
    "load_robot",
    "local_dexterity",
    "monte_carlo",
    "monte_carlo_batch",
    "parse_clearance_toml",
    "pf_batch",
    "serial_error_model",
    "sweep",
    "workspace_gri",
]
