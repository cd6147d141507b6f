"""One result type for every reliability method."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

__all__ = ["DesignPoint", "Diagnostics", "ReliabilityResult", "wilson_interval"]


@dataclass(frozen=True)
class DesignPoint:
    """A most probable failure point found by FORM.

    Attributes:
        u: Coordinates in standard-normal space ``(dim,)``.
        beta: Reliability index ``||u||`` (signed: negative if ``g(0) < 0``).
        importance: Squared direction cosines ``alpha_i^2`` (sum to 1).
        curvatures: Principal curvatures at ``u`` (SORM), or None.
        converged: Whether the search met its convergence criteria.
    """

    u: np.ndarray = field(repr=False)
    beta: float
    importance: np.ndarray = field(repr=False, default=None)
    curvatures: np.ndarray | None = field(repr=False, default=None)
    converged: bool = True


@dataclass(frozen=True)
class Diagnostics:
    """What a method assumed and whether to trust it.

    Attributes:
        n_design_points: Distinct design points found (FORM/SORM/IS), or None.
        curvatures: Principal curvatures per design point.
        undefined: Names of formulas that are undefined here (e.g. ``"tvedt"``).
        proposal_covers_failure_set: IS only: whether the proposal's mixture
            covered every part of the failure set a check found; None if not checked.
        near_singular: The pose is near a singularity (errors grow without bound).
        trusted: False when the approximation should not be trusted.
        warnings: Plain-language warnings for users.
        details: Method-specific extra numbers.
    """

    n_design_points: int | None = None
    curvatures: tuple[tuple[float, ...], ...] = ()
    undefined: tuple[str, ...] = ()
    proposal_covers_failure_set: bool | None = None
    near_singular: bool = False
    trusted: bool = True
    warnings: tuple[str, ...] = ()
    details: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "details", MappingProxyType(dict(self.details)))

    def to_dict(self) -> dict:
        """JSON-friendly dictionary."""
        return {
            "n_design_points": self.n_design_points,
            "curvatures": [list(map(float, c)) for c in self.curvatures],
            "undefined": list(self.undefined),
            "proposal_covers_failure_set": self.proposal_covers_failure_set,
            "near_singular": self.near_singular,
            "trusted": self.trusted,
            "warnings": list(self.warnings),
            "details": {k: _jsonable(v) for k, v in self.details.items()},
        }


def _jsonable(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, Mapping):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    return v


def wilson_interval(failures: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion (sane at 0 and n failures)."""
    if n <= 0:
        return (0.0, 1.0)
    p = failures / n
    den = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, centre - half), min(1.0, centre + half))


@dataclass(frozen=True)
class ReliabilityResult:
    """The failure probability at one pose, with what produced it.

    Attributes:
        method: Method name (``"mc"``, ``"form"``, ``"sorm"``, ``"is"``, ``"exact"``).
        p_f: Estimated ``P(e_T > e_max)``.
        std_error: Standard error of ``p_f``; None for approximations with no error
            bar (FORM, SORM).
        ci95: 95% confidence interval, or None.
        n_samples: Random samples used (0 for FORM/SORM).
        n_evaluations: Limit-state evaluations (values, gradients, Hessians).
        seconds: Wall time in [s].
        seed: Seed of the random generator, or None.
        e_max: Threshold in [m] or [rad].
        component: ``"translation"`` or ``"rotation"``.
        beta: Generalised reliability index ``-Phi^-1(p_f)`` where it applies.
        design_points: Design points found, by increasing beta.
        diagnostics: Trust diagnostics.
        clearance: The clearance spec used (or None if the caller built the limit
            state by hand).
        extras: Method-specific numbers (e.g. each SORM formula's p_f).
    """

    method: str
    p_f: float
    std_error: float | None
    ci95: tuple[float, float] | None
    n_samples: int
    n_evaluations: int
    seconds: float
    seed: int | None = None
    e_max: float = 1e-3
    component: str = "translation"
    beta: float | None = None
    design_points: tuple[DesignPoint, ...] = ()
    diagnostics: Diagnostics = field(default_factory=Diagnostics)
    clearance: Any = None
    extras: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "extras", MappingProxyType(dict(self.extras)))

    @property
    def cov(self) -> float | None:
        """Coefficient of variation of the estimate (``std_error / p_f``)."""
        if self.std_error is None or self.p_f <= 0.0:
            return None
        return self.std_error / self.p_f

    @property
    def reliability(self) -> float:
        """``1 - p_f``."""
        return 1.0 - self.p_f

    def to_dict(self) -> dict:
        """JSON-friendly dictionary (the CLI's ``--json`` output)."""
        return {
            "method": self.method,
            "p_f": self.p_f,
            "std_error": self.std_error,
            "ci95": list(self.ci95) if self.ci95 is not None else None,
            "cov": self.cov,
            "n_samples": self.n_samples,
            "n_evaluations": self.n_evaluations,
            "seconds": self.seconds,
            "seed": self.seed,
            "e_max": self.e_max,
            "component": self.component,
            "beta": self.beta,
            "design_points": {
                "count": len(self.design_points),
                "betas": [float(d.beta) for d in self.design_points],
            },
            "diagnostics": self.diagnostics.to_dict(),
            "extras": {k: _jsonable(v) for k, v in self.extras.items()},
            "clearance": None if self.clearance is None else self.clearance.to_dict(),
        }


def approximation_result(
    method: str,
    p_f: float,
    counting,
    *,
    n_evaluations: int,
    seconds: float,
    seed,
    design_points,
    diagnostics: Diagnostics,
    extras: dict,
) -> ReliabilityResult:
    """The result of an approximation (FORM, SORM): no samples, no error bar, ``beta`` from
    ``p_f``; ``counting`` is the (counting) limit state it ran on."""
    from statistics import NormalDist

    return ReliabilityResult(
        method=method,
        p_f=p_f,
        std_error=None,
        ci95=None,
        n_samples=0,
        n_evaluations=n_evaluations,
        seconds=seconds,
        seed=seed,
        e_max=counting.e_max,
        component=counting.component,
        beta=float(-NormalDist().inv_cdf(p_f)) if 0.0 < p_f < 1.0 else None,
        design_points=design_points,
        diagnostics=diagnostics,
        extras=extras,
    )
