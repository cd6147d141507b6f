"""One result type for every reliability method."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Literal

import numpy as np

from .._serialize import to_jsonable
from ..errors import PinclearError

__all__ = [
    "Z95",
    "DesignPoint",
    "Diagnostics",
    "Interval",
    "ReliabilityResult",
    "generalised_beta",
    "normal_interval",
    "wilson_interval",
]

#: The two-sided 95% standard-normal quantile ``Phi^-1(0.975)``: every 95% interval in
#: pinclear is built from this one constant.
Z95 = 1.959963984540054

try:  # the C quantile behind statistics.NormalDist.inv_cdf, without importing statistics
    from _statistics import _normal_dist_inv_cdf  # type: ignore[import-not-found]
except ImportError:  # pragma: no cover - an interpreter without CPython's accelerator

    def _normal_dist_inv_cdf(p: float, mu: float, sigma: float) -> float:
        from statistics import NormalDist

        return NormalDist(mu, sigma).inv_cdf(p)


def std_normal_cdf(x: float) -> float:
    """``Phi(x)``, the standard normal distribution function (as ``statistics.NormalDist().cdf``)."""
    return 0.5 * (1.0 + math.erf(x / math.sqrt(2.0)))


#: How a result's 95% interval is derived: ``"normal"`` ``p_f +/- Z95 std_error`` (no
#: interval without a standard error), ``"wilson"`` the Wilson score interval of
#: ``failures`` in ``n_samples`` (plain Monte Carlo), ``"upper_bound"`` ``[0, p_f]`` when
#: ``p_f`` is a bound, not an estimate (then no ``beta``).
Interval = Literal["normal", "wilson", "upper_bound"]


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
    importance: np.ndarray | None = field(repr=False, default=None)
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
        return to_jsonable(self)


def wilson_interval(failures: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion (sane at 0 and n failures)."""
    if n <= 0:
        return (0.0, 1.0)
    p = failures / n
    den = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, centre - half), min(1.0, centre + half))


def normal_interval(p_f: float, std_error: float, z: float = Z95) -> tuple[float, float]:
    """``p_f +/- z std_error``, clipped to [0, 1]."""
    half = z * std_error
    return (max(0.0, p_f - half), min(1.0, p_f + half))


def generalised_beta(p_f: float) -> float | None:
    """``-Phi^-1(p_f)`` for ``0 < p_f < 1``, else None (stdlib: no scipy import)."""
    return float(-_normal_dist_inv_cdf(p_f, 0.0, 1.0)) if 0.0 < p_f < 1.0 else None


@dataclass(frozen=True, kw_only=True)
class ReliabilityResult:
    """The failure probability at one pose, with what produced it.

    ``ci95``, ``beta`` and ``cov`` are derived, never chosen by a method: ``ci95`` from
    ``interval`` (``p_f +/- Z95 std_error``, the Wilson interval of ``failures``, or
    ``[0, p_f]`` for a bound), ``beta = -Phi^-1(p_f)``, ``cov = std_error / p_f``.

    Attributes:
        method: Method name (``"mc"``, ``"form"``, ``"sorm"``, ``"is"``, ``"exact"``).
        p_f: Estimated ``P(e_T > e_max)``.
        std_error: Standard error of ``p_f``; None for approximations with no error
            bar (FORM, SORM).
        n_samples: Random samples used (0 for FORM/SORM).
        n_evaluations: Limit-state evaluations (values, gradients, Hessians).
        seconds: Wall time in [s].
        seed: Seed of the random generator, or None.
        e_max: Threshold in [m] or [rad].
        component: ``"translation"`` or ``"rotation"``.
        interval: How ``ci95`` is derived (see :data:`Interval`).
        failures: Failures counted in ``n_samples`` (needed by ``interval="wilson"``).
        design_points: Design points found, by increasing beta.
        diagnostics: Trust diagnostics.
        clearance: The clearance spec used (or None if the caller built the limit
            state by hand).
        extras: Method-specific numbers (e.g. each SORM formula's p_f).
        ci95: Derived 95% confidence interval, or None. Accepted as a keyword for
            compatibility only: a value given must agree with the derived one.
        beta: Derived generalised reliability index ``-Phi^-1(p_f)`` (None where it does
            not apply). Same compatibility rule as ``ci95``.
    """

    method: str
    p_f: float
    std_error: float | None
    n_samples: int
    n_evaluations: int
    seconds: float
    seed: int | None = None
    e_max: float = 1e-3
    component: str = "translation"
    interval: Interval = "normal"
    failures: int | None = None
    design_points: tuple[DesignPoint, ...] = ()
    diagnostics: Diagnostics = field(default_factory=Diagnostics)
    clearance: Any = None
    extras: Mapping[str, Any] = field(default_factory=dict)
    ci95: tuple[float, float] | None = None
    beta: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "extras", MappingProxyType(dict(self.extras)))
        ci95 = self._derived_ci95()
        beta = None if self.interval == "upper_bound" else generalised_beta(self.p_f)
        _check_given("ci95", self.ci95, ci95, self.std_error)
        _check_given("beta", self.beta, beta, None)
        object.__setattr__(self, "ci95", ci95)
        object.__setattr__(self, "beta", beta)

    def _derived_ci95(self) -> tuple[float, float] | None:
        if self.interval == "wilson":
            if self.failures is None:
                raise PinclearError("interval='wilson' needs failures (the count behind p_f)")
            return wilson_interval(self.failures, self.n_samples)
        if self.interval == "upper_bound":
            return (0.0, self.p_f)
        if self.interval != "normal":
            raise PinclearError(
                f"interval {self.interval!r} is unknown: use 'normal', 'wilson' or 'upper_bound'"
            )
        return None if self.std_error is None else normal_interval(self.p_f, self.std_error)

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

    def _json_fields(self) -> dict:
        return {
            "method": self.method,
            "p_f": self.p_f,
            "std_error": self.std_error,
            "ci95": self.ci95,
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
            "diagnostics": self.diagnostics,
            "extras": self.extras,
            "clearance": None if self.clearance is None else self.clearance.to_dict(),
        }

    def to_dict(self) -> dict:
        """JSON-friendly dictionary (the CLI's ``--json`` output)."""
        return to_jsonable(self)


def _check_given(name: str, given, derived, scale: float | None) -> None:
    """A ``ci95``/``beta`` passed to the constructor must be the derived value (to a
    thousandth of the error bar: a z of 1.96 instead of :data:`Z95` passes)."""
    if given is None:
        return
    if derived is None:
        raise PinclearError(f"{name}={given!r} was given but this result has none (derived: None)")
    tol = 1e-3 * (scale or 0.0) + 1e-12 * max(1.0, abs(np.max(np.abs(derived))))
    if np.max(np.abs(np.asarray(given, dtype=float) - np.asarray(derived, dtype=float))) > tol:
        raise PinclearError(f"{name}={given!r} disagrees with the value derived from p_f: {derived!r}")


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
    return ReliabilityResult(
        method=method,
        p_f=p_f,
        std_error=None,
        n_samples=0,
        n_evaluations=n_evaluations,
        seconds=seconds,
        seed=seed,
        e_max=counting.e_max,
        component=counting.component,
        design_points=design_points,
        diagnostics=diagnostics,
        extras=extras,
    )
