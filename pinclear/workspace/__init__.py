"""Workspace regions, quadrature weights, inverse kinematics and mechanisms for GRI."""

from __future__ import annotations

from .ik import IkOptions, IkResult, solve_positions
from .mechanism import Mechanism, SerialMechanism
from .quadrature import Rule1D, rule_1d
from .regions import (
    Box,
    JointBox,
    PointSet,
    Quadrature,
    Region,
    Sphere,
    TorusPart,
    Trajectory,
    paper_3r_torus,
    paper_3r_torus_parameters,
)
from .weights import joint_space_weights, positioning_jacobian, volume_factor

__all__ = [
    "Box",
    "IkOptions",
    "IkResult",
    "JointBox",
    "Mechanism",
    "PointSet",
    "Quadrature",
    "Region",
    "Rule1D",
    "SerialMechanism",
    "Sphere",
    "TorusPart",
    "Trajectory",
    "joint_space_weights",
    "paper_3r_torus",
    "paper_3r_torus_parameters",
    "positioning_jacobian",
    "rule_1d",
    "solve_positions",
    "volume_factor",
]
