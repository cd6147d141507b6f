"""The FORM method (paper Appendix A.2): design points -> ``p_f`` with trust diagnostics.

Unlike the paper, whose implementation used finite-difference derivatives with a step
``iota`` tuned by trial and error, pinclear uses the limit state's exact gradient (and
exact Hessian for the curvature checks): there is no step to tune.

Three answers (``variant``):

- ``"multi"`` (default): the multi-start search, and ``p_f`` the series system of the
  tangent half-spaces at all design points, ``p_f = 1 - Phi_m(beta; R)`` with
  ``R_ij = alpha_i . alpha_j``, which is the better estimate on these failure sets;
- ``"nearest"``: the multi-start search, and ``p_f = Phi(-beta_min)`` at the nearest
  design point (flagged when the union of all of them differs);
- ``"single"``: the paper's FORM, one iHLRF search from the origin and
  ``p_f = Phi(-beta)``;
- ``"paper-fd"``: ``"single"`` with the paper's finite-difference derivatives
  (step ``iota = 1e-4``) and its tolerance ``epsilon = 1e-3``
  (:mod:`~pinclear.reliability.form.paper_fd`).

Both values (nearest point and union) are always in ``extras``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.stats import norm

from ..._validate import choice, resolve_seed
from ..diagnostics import CountingLimitState, wrap
from ..result import DesignPoint, Diagnostics, ReliabilityResult, approximation_result
from .paper_fd import fd_values, prepare
from .search import search_with_probe
from .series import union_of_points
from .trust import DEFAULT_CHECK, form_diagnostics, probe_check, ratio_off, with_exact_check

__all__ = ["VARIANTS", "form"]

#: The values of ``variant`` of :func:`form` and :func:`~pinclear.reliability.sorm.sorm`.
VARIANTS = ("multi", "nearest", "single", "paper-fd")


@dataclass(frozen=True)
class Searched:
    """The design-point search FORM and SORM share, and the result they build on it."""

    #: The counting limit state the search ran on.
    ls: CountingLimitState
    #: The limit state inside it (finite differences for ``"paper-fd"``).
    inner: object
    #: How the derivatives were taken (``extras["derivatives"]``).
    derivatives: str
    #: The design points found (or given), nearest first.
    points: tuple[DesignPoint, ...]
    #: The probe of the search.
    probe: object
    #: The seed used.
    seed: int | None
    #: ``time.perf_counter()`` when the method started.
    start: float

    def result(
        self, method: str, p_f: float, points, diagnostics: Diagnostics, extras: dict
    ) -> ReliabilityResult:
        """The approximation's result: the search's evaluations, time and seed, and
        ``extras`` followed by the evaluation counts and the derivatives note."""
        return approximation_result(
            method,
            p_f,
            self.ls,
            n_evaluations=self.ls.total + fd_values(self.inner),
            seconds=time.perf_counter() - self.start,
            seed=self.seed,
            design_points=points,
            diagnostics=diagnostics,
            extras={**extras, "evaluations": self.ls.counts(), "derivatives": self.derivatives},
        )


def searched(
    limit_state, variant, n_starts, seed, rng, tol, max_iter, check, design_points, *, hessian: bool = False
) -> Searched:
    """The design-point search FORM and SORM share: the (finite-difference, for
    ``"paper-fd"``) counting limit state, its design points and the probe."""
    start = time.perf_counter()
    inner, tol, derivatives = prepare(limit_state, variant, tol, design_points)
    ls = wrap(inner, hessian=hessian)
    gen, seed_used = resolve_seed(seed, rng)
    points, probe = search_with_probe(
        ls,
        design_points,
        multi=variant in ("multi", "nearest"),
        n_starts=n_starts,
        gen=gen,
        tol=tol,
        max_iter=max_iter,
        check=check,
    )
    return Searched(ls, inner, derivatives, points, probe, seed_used, start)


def form(
    limit_state,
    *,
    variant: str = "multi",
    n_starts: int = 8,
    seed: int | None = 0,
    rng: np.random.Generator | None = None,
    tol: float = 1e-6,
    max_iter: int = 200,
    check: int = DEFAULT_CHECK,
    design_points: tuple[DesignPoint, ...] | None = None,
) -> ReliabilityResult:
    """FORM ``p_f`` with every design point found and trust diagnostics.

    The paper's FORM (Appendix A.2) is ``variant="single"``: one Rackwitz search from
    the origin and ``p_f = Phi(-beta)``; the paper evaluated the derivatives by finite
    differences, pinclear uses exact ones.

    Args:
        limit_state: Any object with ``dim``, ``e_max``, ``value(u)``, ``gradient(u)``
            (``hessian(u)`` enables the curvature checks).
        variant: ``"multi"`` (default): multi-start search, ``p_f`` the series system of
            the tangent half-spaces at all design points; ``"nearest"``: multi-start
            search, ``Phi(-beta_min)``; ``"single"``: the paper's search from the origin
            only, ``Phi(-beta)``; ``"paper-fd"``: ``"single"`` with the paper's
            finite-difference derivatives and tolerance (``tol`` is then the paper's
            ``epsilon = 1e-3``).
        n_starts: Random-ray starts of the design-point search.
        seed: Seed (random starts and the check); ignored when ``rng`` is given.
        rng: Explicit generator.
        tol: Convergence tolerance (``|g|/e_max`` and KKT residual).
        max_iter: iHLRF iterations per start.
        check: Samples per level of the independent subset-simulation check (0
            disables it; its evaluations are counted). It compares its ``p_f`` with
            FORM's to set ``diagnostics.trusted``, and its failure samples are extra
            starts of the multi-start search, so design points that carry probability
            are not missed.
        design_points: Reuse design points found before (skips the search).

    Returns:
        A :class:`ReliabilityResult` with ``std_error=None`` (an approximation, no
        error bar), ``beta`` the generalised index ``-Phi^-1(p_f)``, the design
        points, and ``extras`` holding ``p_single``, ``p_multi``, ``beta_min``.

    Raises:
        ReliabilityError: the limit state lacks the protocol or no design point is found.
        InvalidParameterError: a bad option, or ``design_points`` with ``"paper-fd"``.
    """
    variant = choice("variant", variant, VARIANTS)
    run = searched(limit_state, variant, n_starts, seed, rng, tol, max_iter, check, design_points)
    points, n_search = run.points, run.ls.total
    p, answers, diag = _answer(points, variant, run.probe)
    factors = [ratio_off(c, 1.0) for c in diag.details.get("breitung_factors", [])]
    diag = with_exact_check(
        diag,
        limit_state,
        p,
        f"FORM ({variant})",
        check=check,
        seed=run.seed,
        spread=max(factors, default=1.0),
    )
    extras = {
        "variant": variant,
        "p_single": answers["p_single"],
        "p_multi": answers["p_multi"],
        "beta_min": points[0].beta,
        "union": answers["union"],
        "union_bounds": answers["union_bounds"],
        "n_evaluations_search": n_search,
    }
    return run.result("form", p, points, diag, extras)


def _answer(points, variant: str, probe) -> tuple[float, dict, Diagnostics]:
    """FORM's ``p_f`` for ``variant``, both answers (nearest point, union), diagnostics."""
    p_single = float(norm.sf(points[0].beta))
    p_multi, union = union_of_points(points)
    p = p_multi if variant == "multi" else p_single
    msgs, det, ok = probe_check(p, probe, f"FORM ({variant})")
    diag = form_diagnostics(points, variant, p_single, p_multi, union, msgs, det, ok)
    return (
        p,
        {"p_single": p_single, "p_multi": p_multi, "union": union["method"], "union_bounds": union["bounds"]},
        diag,
    )
