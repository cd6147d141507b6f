"""Decisions above the indices: sensitivities, tolerance allocation, task reliability, design.

Which clearance matters (:mod:`.sensitivity`), what tolerance to draw
(:mod:`.allocate`), will a path succeed (:mod:`.task`), which design to build
(:mod:`.optimize`).
"""

from .allocate import Allocation, allocate
from .optimize import OptimizationResult, optimize
from .sensitivity import (
    JointSensitivity,
    ParameterSensitivity,
    SensitivityResult,
    region_sensitivity,
    sensitivity,
)
from .task import TaskResult, read_trajectory, task_reliability

__all__ = [
    "Allocation",
    "JointSensitivity",
    "OptimizationResult",
    "ParameterSensitivity",
    "SensitivityResult",
    "TaskResult",
    "allocate",
    "optimize",
    "read_trajectory",
    "region_sensitivity",
    "sensitivity",
    "task_reliability",
]
