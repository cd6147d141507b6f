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
``R_ij = alpha_i . alpha_j`` (``variant="multi"``, default); ``variant="nearest"`` uses
the nearest design point of the multi-start search only, ``variant="single"`` the one
design point of the paper's search from the origin.

The paper's SORM used finite-difference Hessians (step ``iota``) and a tolerance
``epsilon`` tuned by trial and error; pinclear uses exact derivatives, and
``variant="paper-fd"`` the paper's (:mod:`~pinclear.reliability.form.paper_fd`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import erfcx
from scipy.stats import norm

from .._validate import choice
from .diagnostics import CountingLimitState
from .form import (
    DEFAULT_CHECK,
    TRUST_RATIO,
    VARIANTS,
    alphas,
    principal_curvatures,
    probe_check,
    ratio_off,
    series_system,
    union_of_points,
)
from .form.method import searched
from .form.trust import with_exact_check
from .result import DesignPoint, Diagnostics, ReliabilityResult

__all__ = ["FORMULAS", "breitung", "combine_all", "hohenbichler", "sorm", "tvedt", "with_curvatures"]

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
        return float(norm.sf(b) * np.prod(fac**-0.5))

    return _flip(float(beta), kappa, f)


def hohenbichler(beta: float, kappa) -> float | None:
    """Hohenbichler-Rackwitz: ``psi = phi(beta)/Phi(-beta)`` in place of ``beta``."""

    def f(b, k):
        psi = 1.0 / _mills(b)
        fac = 1.0 + psi * k
        if np.any(fac <= 0.0):
            return None
        return float(norm.sf(b) * np.prod(fac**-0.5))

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
        p1 = float(np.prod(f1**-0.5))
        p2 = float(np.prod(f2**-0.5))
        p3 = complex(np.prod(1.0 / np.sqrt(1.0 + (b + 1j) * k.astype(complex)))).real
        phi = float(norm.pdf(b))
        term = phi * (b * _mills(b) - 1.0)  # b Phi(-b) - phi(b), without cancellation
        a1 = float(norm.sf(b)) * p1
        a2 = term * (p1 - p2)
        a3 = (b + 1.0) * term * (p1 - p3)
        return a1 + a2 + a3

    return _flip(float(beta), kappa, f)


_FUNCS = {"breitung": breitung, "hohenbichler": hohenbichler, "tvedt": tvedt}


def with_curvatures(ls: CountingLimitState, points) -> tuple[DesignPoint, ...]:
    """``points`` with their principal curvatures (computed where they are missing)."""
    out = []
    for p in points:
        if p.curvatures is None:
            kappa, _ = principal_curvatures(ls, p.u)
            p = DesignPoint(
                u=p.u, beta=p.beta, importance=p.importance, curvatures=kappa, converged=p.converged
            )
        out.append(p)
    return tuple(out)


def _equivalent_beta(p: float) -> float:
    return float(-norm.ppf(min(max(p, 1e-300), 1.0 - 1e-16)))


def _series(vals: list[float], normals: np.ndarray) -> float:
    """Per-point probabilities ``vals`` combined as a series system (one point: itself)."""
    if len(vals) == 1:
        return float(vals[0])
    return series_system([_equivalent_beta(v) for v in vals], normals)[0]


def _per_point(points) -> list[dict]:
    """Per design point: ``beta``, FORM's value, ``min(1 + beta kappa)`` and each formula."""
    rows = []
    for p in points:
        row = {
            "beta": p.beta,
            "form": float(norm.sf(p.beta)),
            "min_1_plus_beta_kappa": float(np.min(1.0 + p.beta * p.curvatures)) if p.curvatures.size else 1.0,
        }
        for name, fn in _FUNCS.items():
            row[name] = fn(p.beta, p.curvatures)
        rows.append(row)
    return rows


def _combine(per_point: list[dict], name: str, normals: np.ndarray) -> float | None:
    """Series-system value of formula ``name`` over the rows (None if undefined at one)."""
    vals = [r[name] for r in per_point]
    if any(v is None for v in vals):
        return None
    return _series(vals, normals)


def combine_all(points, name: str) -> float | None:
    """Series-system value of formula ``name`` over all ``points`` (None if undefined)."""
    vals = [_FUNCS[name](p.beta, p.curvatures) for p in points]
    defined = [v for v in vals if v is not None]
    if len(defined) < len(vals):
        return None
    return _series(defined, alphas(points))


def _chosen_value(
    per_point: list[dict], p_by: dict, chosen: str, normals: np.ndarray
) -> tuple[float, bool, list[str]]:
    """``(p, fallback, warnings)``: formula ``chosen``, FORM where it is undefined."""
    if p_by[chosen] is not None:
        return float(p_by[chosen]), False, []
    # FORM stands in at the points where the formula is undefined: said, not hidden
    vals = [r[chosen] if r[chosen] is not None else r["form"] for r in per_point]
    bad = [i for i, r in enumerate(per_point) if r[chosen] is None]
    return (
        float(_series(vals, normals)),
        True,
        [
            f"the {chosen} formula is undefined at design point(s) {bad} (1 + c kappa <= 0: "
            "the failure surface curves around the origin faster than the formula allows); "
            "FORM's Phi(-beta) was used there instead, so p_f is a first-order value at those "
            "points: do not trust it"
        ],
    )


def _formula_checks(p_by: dict, chosen: str) -> tuple[list[str], bool]:
    """Warnings on the other undefined formulas, and whether the defined ones agree."""
    warnings = [
        f"the {name} formula is undefined at some design point"
        for name in FORMULAS
        if p_by[name] is None and name != chosen
    ]
    defined = [v for v in p_by.values() if v is not None]
    if len(defined) >= 2 and ratio_off(max(defined), min(defined)) > TRUST_RATIO:
        warnings.append(
            "the second-order formulas disagree ("
            + ", ".join(f"{n} {p_by[n]:.3g}" for n in FORMULAS if p_by[n] is not None)
            + "): the curvature is too strong for an asymptotic formula; use 'exact' or 'is'"
        )
        return warnings, False
    return warnings, True


def _left_out_check(points, variant: str, chosen: str, p: float) -> tuple[list[str], bool]:
    """Flag a single-point value when the series system of all points differs."""
    if variant == "multi" or len(points) <= 1:
        return [], True
    p_all = combine_all(points, chosen)
    if p_all is not None and ratio_off(p_all, p) > TRUST_RATIO:
        return [
            f"SORM found {len(points)} design points; the single-point value keeps only "
            f"the nearest and the series system of all of them is {p_all / p:.3g} times "
            "larger: use variant='multi' or a sampling method"
        ], False
    return [], True


@dataclass(frozen=True)
class _SecondOrder:
    """The second-order answer at the design points, before the outside checks."""

    p: float
    chosen: str
    p_by: dict
    per_point: list
    undefined: tuple[str, ...]
    fallback: bool
    warnings: tuple[str, ...]
    trusted: bool


def _second_order(points, variant: str, formula: str) -> _SecondOrder:
    """Every formula at the points ``variant`` keeps, the chosen one, its own checks."""
    used = points if variant == "multi" else points[:1]
    normals = alphas(used)
    per_point = _per_point(used)
    p_by = {name: _combine(per_point, name, normals) for name in FORMULAS}
    undefined = tuple(name for name in FORMULAS if p_by[name] is None)
    chosen = next((n for n in FORMULAS if p_by[n] is not None), "tvedt") if formula == "all" else formula
    p, fallback, warnings = _chosen_value(per_point, p_by, chosen, normals)
    more, formulas_ok = _formula_checks(p_by, chosen)
    warnings += more
    converged = all(pt.converged for pt in points)
    if not converged:
        warnings.append("a design-point search did not converge")
    return _SecondOrder(
        p=p,
        chosen=chosen,
        p_by=p_by,
        per_point=per_point,
        undefined=undefined,
        fallback=fallback,
        warnings=tuple(warnings),
        trusted=not fallback and formulas_ok and converged,
    )


def _diagnostics(points, so: _SecondOrder, variant: str, probe) -> Diagnostics:
    """SORM's :class:`Diagnostics`: its own checks, the points left out, the probe."""
    more, all_ok = _left_out_check(points, variant, so.chosen, so.p)
    msgs, det, probe_ok = probe_check(so.p, probe, f"SORM ({so.chosen}, {variant})")
    return Diagnostics(
        n_design_points=len(points),
        curvatures=tuple(tuple(map(float, pt.curvatures)) for pt in points),
        undefined=so.undefined,
        trusted=so.trusted and all_ok and probe_ok,
        warnings=so.warnings + tuple(more + msgs),
        details={
            "betas": [pt.beta for pt in points],
            "formula": so.chosen,
            "fallback": so.fallback,
            "min_1_plus_beta_kappa": [r["min_1_plus_beta_kappa"] for r in so.per_point],
            **det,
        },
    )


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
    check: int = DEFAULT_CHECK,
    design_points: tuple[DesignPoint, ...] | None = None,
) -> ReliabilityResult:
    """SORM ``p_f`` (Breitung, Hohenbichler, Tvedt) with trust diagnostics.

    The paper's SORM is ``formula="breitung", variant="single"`` (with exact instead of
    finite-difference derivatives).

    Args:
        limit_state: Any object with ``dim``, ``e_max``, ``value``, ``gradient`` and
            ``hessian`` (exact).
        formula: ``"breitung"`` (default, the paper's Eq. 23), ``"hohenbichler"``,
            ``"tvedt"``, or ``"all"``: the first formula of ``FORMULAS`` defined at
            every design point. All three are always in ``extras``.
        variant: ``"multi"`` (default): multi-start search, series system over all
            design points; ``"nearest"``: multi-start search, the nearest point only;
            ``"single"``: the paper's search from the origin, its one point;
            ``"paper-fd"``: ``"single"`` with the paper's finite-difference gradient
            and Hessian (``iota = 1e-4``) and tolerance ``epsilon = 1e-3``.
        n_starts: As for :func:`~pinclear.reliability.form.form`.
        seed: As for :func:`~pinclear.reliability.form.form`.
        rng: As for :func:`~pinclear.reliability.form.form`.
        tol: As for :func:`~pinclear.reliability.form.form`.
        max_iter: As for :func:`~pinclear.reliability.form.form`.
        check: As for :func:`~pinclear.reliability.form.form`.
        design_points: As for :func:`~pinclear.reliability.form.form`.

    Returns:
        A :class:`ReliabilityResult` (``std_error=None``): ``extras["p_by_formula"]``
        maps each formula to its combined ``p_f`` (None where undefined) and
        ``extras["per_point"]`` lists each design point's values.

    Raises:
        ReliabilityError: no Hessian, or no design point found.
        InvalidParameterError: a bad option.
    """
    formula = choice("formula", formula, (*FORMULAS, "all"))
    variant = choice("variant", variant, VARIANTS)
    run = searched(
        limit_state, variant, n_starts, seed, rng, tol, max_iter, check, design_points, hessian=True
    )
    points = with_curvatures(run.ls, run.points)
    so = _second_order(points, variant, formula)
    p_multi_form, _ = union_of_points(points)
    diag = _diagnostics(points, so, variant, run.probe)
    p = so.p
    defined = [v for v in so.p_by.values() if v is not None]
    spread = ratio_off(max(defined), min(defined)) if len(defined) >= 2 else 1.0
    diag = with_exact_check(
        diag, limit_state, p, f"SORM ({so.chosen}, {variant})", check=check, seed=run.seed, spread=spread
    )
    extras = {
        "formula": so.chosen,
        "variant": variant,
        "p_by_formula": so.p_by,
        "per_point": so.per_point,
        "p_form_single": float(norm.sf(points[0].beta)),
        "p_form_multi": p_multi_form,
    }
    return run.result("sorm", p, points, diag, extras)
