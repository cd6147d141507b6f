"""The result of a GRI computation: the index, its uncertainty and the per-pose values."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._serialize import to_jsonable


@dataclass(frozen=True)
class GriResult:
    """The global reliability index over a region, with what produced it.

    Attributes:
        gri: ``sum(w p_f) / sum(w)``.
        std_error: Combined uncertainty ``sqrt(sampling^2 + quadrature^2)`` (None when
            neither is known).
        sampling_std_error: Part from the ``p_f`` estimates (None for methods without
            error bars).
        sampling_error_kind: ``"batch-means"``, ``"correlated-bound"``, ``"replicates"``
            (batched exact: spread of the replicate GRIs on shared angle points) or ``"none"``.
        quadrature_error: ``|GRI - GRI_low|`` from the embedded lower-order rule, or None.
        method: Reliability method of the ``p_f``.
        n_points: Points (poses) in the average.
        n_samples: Samples per pose (sampling methods), else 0.
        seed: Seed used, or None.
        e_max: Threshold.
        component: Measured error component.
        p_f: ``(P,)`` failure probability per point.
        p_f_std_error: ``(P,)`` their standard errors (NaN where unknown).
        weights: ``(P,)`` quadrature weights.
        volume: Closed-form measure of the region (None if it has none).
        gci: Global conditioning index over the same points, or None.
        dexterity: ``(P,)`` local dexterity, or None.
        points: ``(P, 3)`` task-space points, or None.
        configurations: ``(P, nq)``, or None.
        n_unreachable: Region points without an inverse-kinematics solution (left
            out of the average when the caller allowed it).
        unreachable_points: ``(k, 3)`` those points.
        seconds: Wall time in [s].
        label: Region description.
        warnings: Plain-language warnings.
        details: Extra numbers (kernel, dtype, per-stage timings).
    """

    gri: float
    std_error: float | None
    sampling_std_error: float | None
    sampling_error_kind: str
    quadrature_error: float | None
    method: str
    n_points: int
    n_samples: int
    seed: int | None
    e_max: float
    component: str
    p_f: np.ndarray = field(repr=False)
    p_f_std_error: np.ndarray = field(repr=False)
    weights: np.ndarray = field(repr=False)
    volume: float | None = None
    gci: float | None = None
    dexterity: np.ndarray | None = field(default=None, repr=False)
    points: np.ndarray | None = field(default=None, repr=False)
    configurations: np.ndarray | None = field(default=None, repr=False)
    n_unreachable: int = 0
    unreachable_points: np.ndarray | None = field(default=None, repr=False)
    seconds: float = 0.0
    label: str = ""
    warnings: tuple[str, ...] = ()
    details: dict = field(default_factory=dict, repr=False)

    @property
    def weight_sum(self) -> float:
        """Sum of the weights (the quadrature's volume)."""
        return float(np.sum(self.weights))

    def _json_fields(self, *, arrays: bool = False) -> dict[str, Any]:
        """The JSON shape: the summary (``weight_sum``, ``p_f_min``/``p_f_max``, ``region``),
        and with ``arrays`` the per-point data (unknown standard errors as None)."""
        out: dict[str, Any] = {
            "gri": self.gri,
            "std_error": self.std_error,
            "sampling_std_error": self.sampling_std_error,
            "sampling_error_kind": self.sampling_error_kind,
            "quadrature_error": self.quadrature_error,
            "gci": self.gci,
            "method": self.method,
            "n_points": self.n_points,
            "n_samples": self.n_samples,
            "seed": self.seed,
            "e_max": self.e_max,
            "component": self.component,
            "volume": self.volume,
            "weight_sum": self.weight_sum,
            "n_unreachable": self.n_unreachable,
            "p_f_min": float(np.min(self.p_f)),
            "p_f_max": float(np.max(self.p_f)),
            "seconds": self.seconds,
            "region": self.label,
            "warnings": self.warnings,
            "details": self.details,
        }
        if arrays:
            out["p_f"] = self.p_f
            out["p_f_std_error"] = to_jsonable(self.p_f_std_error, nan_as_none=True)
            out["weights"] = self.weights
            if self.points is not None:
                out["points"] = self.points
            if self.dexterity is not None:
                out["dexterity"] = self.dexterity
            if self.unreachable_points is not None and len(self.unreachable_points):
                out["unreachable_points"] = self.unreachable_points
        return out

    def to_dict(self, *, arrays: bool = False) -> dict:
        """JSON-friendly dictionary; ``arrays=True`` adds the per-point data."""
        return to_jsonable(self._json_fields(arrays=arrays))
