"""pinclear: kinematic reliability of manipulators with joint clearances, on Pinocchio.

The question it answers: how likely is this manipulator, with its joint clearances, to
miss its target by more than ``e_max``, at one pose and over its workspace?

Quick start::

    import pinclear
    robot = pinclear.load_robot("paper_3r")            # or "ur5", "panda", a URDF path
    res = pinclear.failure_probability(robot.model, robot.data(), [0.3, -1.0, -1.2], "ee")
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
from .indices import GriResult, gci, gri, local_dexterity, workspace_gri
from .limit_state import (
    ClearanceLimitState,
    LinearErrorModel,
    clearance_limit_state,
    serial_error_model,
)
from .models import DHRow, dh_urdf, paper_3r_urdf
from .propagation import clearance_joints, error_map, exact_error, exact_errors
from .reliability import (
    DesignPoint,
    Diagnostics,
    ReliabilityResult,
    available_methods,
    estimate,
)
from .reliability.mc import monte_carlo, monte_carlo_batch
from .robots import Robot, load_robot
from .workspace import (
    Box,
    JointBox,
    PointSet,
    SerialMechanism,
    Sphere,
    TorusPart,
    Trajectory,
    paper_3r_torus,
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
    "DEFAULT_COV",
    "DHRow",
    "DesignPoint",
    "Diagnostics",
    "GriResult",
    "InvalidParameterError",
    "JointBox",
    "JointClearance",
    "LinearErrorModel",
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
    "load_clearance_toml",
    "load_robot",
    "local_dexterity",
    "monte_carlo",
    "monte_carlo_batch",
    "paper_3r_torus",
    "paper_3r_urdf",
    "parse_clearance_toml",
    "pf_batch",
    "serial_error_model",
    "sweep",
    "workspace_gri",
]
