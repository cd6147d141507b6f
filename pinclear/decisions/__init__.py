"""From analysis to decisions: tolerance allocation and optimal design."""

from .allocate import Allocation, allocate

__all__ = ["Allocation", "allocate"]
