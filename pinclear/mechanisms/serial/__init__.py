"""Serial arms: clearance frames, the error map ``M(q)``, the exact error, IK, the mechanism."""

from __future__ import annotations

from .ik import IkOptions, solve_positions
from .mechanism import SerialChain, SerialMechanism, clearance_limit_state, serial_error_model
from .propagation import (
    ClearanceFrame,
    clearance_joints,
    configuration,
    error_map,
    exact_error,
    exact_errors,
    frame_id,
    frame_position_jacobian,
)

__all__ = [
    "ClearanceFrame",
    "IkOptions",
    "SerialChain",
    "SerialMechanism",
    "clearance_joints",
    "clearance_limit_state",
    "configuration",
    "error_map",
    "exact_error",
    "exact_errors",
    "frame_id",
    "frame_position_jacobian",
    "serial_error_model",
    "solve_positions",
]
