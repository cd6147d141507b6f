"""From analysis to decisions: tolerance allocation and optimal design."""

from .allocate import Allocation, allocate
from .optimize import OptimizationResult, optimize

__all__ = ["Allocation", "OptimizationResult", "allocate", "optimize"]
