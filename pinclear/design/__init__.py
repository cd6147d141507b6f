"""Design studies above the indices: sweeps of GRI and GCI along families of designs."""

from __future__ import annotations

from .sweep import SweepResult, sweep

__all__ = ["SweepResult", "sweep"]
