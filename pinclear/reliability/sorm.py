"""Second-order reliability (SORM, paper Appendix A.3, Eq. 23) at every design point.

At each design point found by :func:`~pinclear.reliability.form.find_design_points`,
the principal curvatures ``kappa_j`` of the failure surface come from the limit
state's exact Hessian projected on the tangent plane,
``kappa = eig(B^T H B) / |grad g|`` (:func:`~pinclear.reliability.form.principal_curvatures`).
**Sign convention: kappa > 0 where the failure surface curves away from the origin**
(failure set locally smaller than FORM's half-space), so that the paraboloid
``g = beta - u_n + 0.5 sum_j kappa_j y_j^2`` has curvatures ``kappa_j``. Three formulas:

- Breitung (1984): ``Phi(-beta) prod (1 + beta kappa_j)^(-1/2)`` (the paper's Eq. 23);
- Hohenbichler and Rackwitz (1988): ``Phi(-beta) prod (1 + psi kappa_j)^(-1/2)`` with
  ``psi = phi(beta) / Phi(-beta)``;
- Tvedt (1990): the three-term formula
  ``A1 + A2 + A3`` (see :func:`tvedt`).

A formula is *undefined* where a factor ``1 + c kappa_j <= 0``; it is then reported
as undefined in the result (``diagnostics.undefined`` and a warning), never as 0 or
NaN, and FORM's ``Phi(-beta)`` stands in at that point. For ``beta < 0`` (the origin
fails) each formula is applied to the safe set (``-g``: ``beta -> -beta``,
``kappa -> -kappa``) and ``p_f = 1 - p_safe``.

Across design points the per-point probabilities are turned into equivalent indices
``beta_i = -Phi^-1(p_i)`` and combined as a series system with the FORM correlation
``R_ij = alpha_i . alpha_j`` (``variant="multi"``, default); ``variant="single"`` uses
the nearest design point only, as the paper.

The paper's SORM used finite-difference Hessians (step ``iota``) and a tolerance
``epsilon`` tuned by trial and error; pinclear uses exact derivatives.
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.special import erfcx
from scipy.stats import norm

from .._validate import resolve_seed
from ..errors import InvalidParameterError
from .diagnostics import wrap
from .form import (
    DEFAULT_CHECK,
    TRUST_RATIO,
    _alphas,
    _check_positive_int,
    _ratio_off,
    principal_curvatures,
    probe_check,
    search_with_probe,
    series_system,
    union_of_points,
)
from .result import DesignPoint, Diagnostics, ReliabilityResult

__all__ = ["FORMULAS", "breitung", "hohenbichler", "sorm", "tvedt"]

#: The asymptotic formulas, in order of preference for ``formula="all"``.
FORMULAS = ("tvedt", "hohenbichler", "breitung")


def _mills(beta: float) -> float:
    """``Phi(-beta) / phi(beta)`` without underflow."""
    return 0.5 * math.sqrt(2.0 * math.pi) * float(erfcx(beta / math.sqrt(2.0)))


def _flip(beta: float, kappa: np.ndarray, positive) -> float | None:
    """Apply ``positive(beta>=0, kappa)`` directly or to the safe set when ``beta < 0``."""
    kappa = np.asarray(kappa, dtype=float).ravel()
    if beta >= 0.0:
        return positive(beta, kappa)
    safe = positive(-beta, -kappa)
    return None if safe is None else 1.0 - safe


def breitung(beta: float, kappa) -> float | None:
    """Breitung's ``Phi(-beta) prod (1 + beta kappa_j)^(-1/2)``; None if undefined."""

    def f(b, k):
        fac = 1.0 + b * k
        if np.any(fac <= 0.0):
            return None
        return float(norm.sf(b) * np.prod(fac ** -0.5))

    return _flip(float(beta), kappa, f)


def hohenbichler(beta: float, kappa) -> float | None:
    """Hohenbichler-Rackwitz: ``psi = phi(beta)/Phi(-beta)`` in place of ``beta``."""

    def f(b, k):
        psi = 1.0 / _mills(b)
        fac = 1.0 + psi * k
        if np.any(fac <= 0.0):
            return None
        return float(norm.sf(b) * np.prod(fac ** -0.5))

    return _flip(float(beta), kappa, f)


def tvedt(beta: float, kappa) -> float | None:
    """Tvedt's three-term formula; None if ``1 + beta kappa`` or ``1 + (beta+1) kappa <= 0``.

    ``A1 = Phi(-b) P(b)``, ``A2 = [b Phi(-b) - phi(b)] (P(b) - P(b+1))``,
    ``A3 = (b+1) [b Phi(-b) - phi(b)] (P(b) - Re P(b+i))`` with
    ``P(x) = prod (1 + x kappa_j)^(-1/2)`` (principal branch for complex ``x``).
    """

    def f(b, k):
        f1 = 1.0 + b * k
        f2 = 1.0 + (b + 1.0) * k
        if np.any(f1 <= 0.0) or np.any(f2 <= 0.0):
            return None
        p1 = float(np.prod(f1 ** -0.5))
        p2 = float(np.prod(f2 ** -0.5))
        p3 = complex(np.prod(1.0 / np.sqrt(1.0 + (b + 1j) * k.astype(complex)))).real
        phi = float(norm.pdf(b))
        term = phi * (b * _mills(b) - 1.0)  # b Phi(-b) - phi(b), without cancellation
        a1 = float(norm.sf(b)) * p1
        a2 = term * (p1 - p2)
        a3 = (b + 1.0) * term * (p1 - p3)
        return a1 + a2 + a3

    return _flip(float(beta), kappa, f)


_FUNCS = {"breitung": breitung, "hohenbichler": hohenbichler, "tvedt": tvedt}


def _with_curvatures(ls, points) -> tuple[DesignPoint, ...]:
    out = []
    for p in points:
        if p.curvatures is None:
            kappa, _ = principal_curvatures(ls, p.u)
            p = DesignPoint(u=p.u, beta=p.beta, importance=p.importance, curvatures=kappa,
                            converged=p.converged)
        out.append(p)
    return tuple(out)


def _equivalent_beta(p: float) -> float:
    return float(-norm.ppf(min(max(p, 1e-300), 1.0 - 1e-16)))


def sorm(
    limit_state,
    *,
    formula: str = "breitung",
    variant: str = "multi",
    n_starts: int = 8,
    seed: int | None = 0,
    rng: np.random.Generator | None = None,
    tol: float = 1e-6,
    max_iter: int = 200,
    multi: bool = True,
    check: int = DEFAULT_CHECK,
    design_points: tuple[DesignPoint, ...] | None = None,
    clearance=None,
) -> ReliabilityResult:
    """SORM ``p_f`` (Breitung, Hohenbichler, Tvedt) with trust diagnostics.

    The paper's SORM is ``formula="breitung", variant="single", multi=False`` (with
    exact instead of finite-difference derivatives).

    Args:
        limit_state: Any object with ``dim``, ``e_max``, ``value``, ``gradient`` and
            ``hessian`` (exact).
        formula: ``"breitung"`` (default, the paper's Eq. 23), ``"hohenbichler"``,
            ``"tvedt"``, or ``"all"``: the first formula of ``FORMULAS`` defined at
            every design point. All three are always in ``extras``.
        variant: ``"multi"``: series system over all design points; ``"single"``: the
            nearest one only.
        n_starts, seed, rng, tol, max_iter, multi, check, design_points, clearance:
            As for :func:`~pinclear.reliability.form.form`.

    Returns:
        A :class:`ReliabilityResult` (``std_error=None``): ``extras["p_by_formula"]``
        maps each formula to its combined ``p_f`` (None where undefined) and
        ``extras["per_point"]`` lists each design point's values.

    Raises:
        ReliabilityError: no Hessian, or no design point found.
        InvalidParameterError: a bad option.
    """
    if formula not in (*FORMULAS, "all"):
        raise InvalidParameterError(
            f"formula={formula!r} is not valid; valid: {sorted((*FORMULAS, 'all'))}")
    if variant not in ("multi", "single"):
        raise InvalidParameterError(f"variant={variant!r} is not valid; valid: 'multi', 'single'")
    check = _check_positive_int("check", check, 0)
    start = time.perf_counter()
    ls = wrap(limit_state, hessian=True)
    gen, seed_used = resolve_seed(seed, rng)
    points, probe = search_with_probe(ls, design_points, multi=multi, n_starts=n_starts,
                                      gen=gen, tol=tol, max_iter=max_iter, check=check)
    points = _with_curvatures(ls, points)
    used = points if variant == "multi" else points[:1]
    alphas = _alphas(used)

    per_point = []
    for p in used:
        row = {"beta": p.beta, "form": float(norm.sf(p.beta)),
               "min_1_plus_beta_kappa": float(np.min(1.0 + p.beta * p.curvatures))
               if p.curvatures.size else 1.0}
        for name, fn in _FUNCS.items():
            row[name] = fn(p.beta, p.curvatures)
        per_point.append(row)

    def combine(name: str) -> float | None:
        vals = [r[name] for r in per_point]
        if any(v is None for v in vals):
            return None
        if len(vals) == 1:
            return float(vals[0])
        return series_system([_equivalent_beta(v) for v in vals], alphas)[0]

    p_by = {name: combine(name) for name in FORMULAS}
    undefined = tuple(name for name in FORMULAS if p_by[name] is None)
    if formula == "all":
        chosen = next((n for n in FORMULAS if p_by[n] is not None), "tvedt")
    else:
        chosen = formula
    warnings: list[str] = []
    trusted = True
    if p_by[chosen] is not None:
        p = float(p_by[chosen])
        fallback = False
    else:
        # FORM stands in at the points where the formula is undefined: said, not hidden
        vals = [r[chosen] if r[chosen] is not None else r["form"] for r in per_point]
        p = float(vals[0]) if len(vals) == 1 else series_system(
            [_equivalent_beta(v) for v in vals], alphas)[0]
        fallback = True
        trusted = False
        bad = [i for i, r in enumerate(per_point) if r[chosen] is None]
        warnings.append(
            f"the {chosen} formula is undefined at design point(s) {bad} (1 + c kappa <= 0: "
            "the failure surface curves around the origin faster than the formula allows); "
            "FORM's Phi(-beta) was used there instead, so p_f is a first-order value at those "
            "points: do not trust it")
    for name in undefined:
        if name != chosen:
            warnings.append(f"the {name} formula is undefined at some design point")
    defined = [v for v in p_by.values() if v is not None]
    if len(defined) >= 2 and _ratio_off(max(defined), min(defined)) > TRUST_RATIO:
        trusted = False
        warnings.append(
            "the second-order formulas disagree ("
            + ", ".join(f"{n} {p_by[n]:.3g}" for n in FORMULAS if p_by[n] is not None)
            + "): the curvature is too strong for an asymptotic formula; use 'exact' or 'is'")
    if not all(pt.converged for pt in points):
        trusted = False
        warnings.append("a design-point search did not converge")
    p_multi_form, _ = union_of_points(points)
    if variant == "single" and len(points) > 1:
        p_all = combine_all(points, chosen)
        if p_all is not None and _ratio_off(p_all, p) > TRUST_RATIO:
            trusted = False
            warnings.append(
                f"SORM found {len(points)} design points; the single-point value keeps only "
                f"the nearest and the series system of all of them is {p_all / p:.3g} times "
                "larger: use variant='multi' or a sampling method")
    msgs, det, ok = probe_check(p, probe, f"SORM ({chosen}, {variant})")
    warnings.extend(msgs)
    trusted = trusted and ok
    diag = Diagnostics(
        n_design_points=len(points),
        curvatures=tuple(tuple(map(float, pt.curvatures)) for pt in points),
        undefined=undefined,
        trusted=trusted,
        warnings=tuple(warnings),
        details={"betas": [pt.beta for pt in points], "formula": chosen, "fallback": fallback,
                 "min_1_plus_beta_kappa": [r["min_1_plus_beta_kappa"] for r in per_point],
                 **det},
    )
    return ReliabilityResult(
        method="sorm", p_f=p, std_error=None, ci95=None, n_samples=0,
        n_evaluations=ls.total, seconds=time.perf_counter() - start, seed=seed_used,
        e_max=ls.e_max, component=getattr(limit_state, "component", "translation"),
        beta=float(-norm.ppf(p)) if 0.0 < p < 1.0 else None, design_points=points,
        diagnostics=diag, clearance=clearance,
        extras={"formula": chosen, "variant": variant, "p_by_formula": p_by,
                "per_point": per_point, "p_form_single": float(norm.sf(points[0].beta)),
                "p_form_multi": p_multi_form, "evaluations": ls.counts(),
                "derivatives": "exact"},
    )


def combine_all(points, name: str) -> float | None:
    """Series-system value of formula ``name`` over all ``points`` (None if undefined)."""
    vals = [_FUNCS[name](p.beta, p.curvatures) for p in points]
    if any(v is None for v in vals):
        return None
    if len(vals) == 1:
        return float(vals[0])
    return series_system([_equivalent_beta(v) for v in vals], _alphas(points))[0]
