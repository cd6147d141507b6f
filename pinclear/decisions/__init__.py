"""Decisions from the reliability analysis: which clearance matters, will a task succeed."""

from .sensitivity import (
    JointSensitivity,
    ParameterSensitivity,
    SensitivityResult,
    region_sensitivity,
    sensitivity,
)
from .task import TaskResult, read_trajectory, task_reliability

__all__ = [
    "JointSensitivity",
    "ParameterSensitivity",
    "SensitivityResult",
    "TaskResult",
    "read_trajectory",
    "region_sensitivity",
    "sensitivity",
    "task_reliability",
]
