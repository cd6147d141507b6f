"""The series system of FORM: the union of the tangent half-spaces at the design points.

``P(union_i {alpha_i . u > beta_i})`` for standard-normal ``u`` is ``1 - Phi_m(beta; R)``
with ``R_ij = alpha_i . alpha_j``: exact for up to :data:`MAX_EXACT_UNION` half-spaces,
Ditlevsen's bounds beyond that.
"""

from __future__ import annotations

import numpy as np
from scipy.stats import multivariate_normal, norm

from ...errors import InvalidParameterError, ReliabilityError

__all__ = ["GENZ_SEED", "MAX_EXACT_UNION", "NEGLIGIBLE_TERM", "alphas", "series_system", "union_of_points"]

#: Largest number of design points combined with the exact multivariate normal CDF;
#: beyond it, Ditlevsen's bounds (the upper bound is reported).
MAX_EXACT_UNION = 10
#: Series system: a half-space whose own probability is below this fraction of the union
#: so far is left out of the exact sum (its term is at most that; reported in the bounds).
NEGLIGIBLE_TERM = 1e-5
#: Seed of the randomised quasi-Monte Carlo lattice of Genz's algorithm, fixed so that
#: the series system is a function of its inputs (scipy otherwise draws from numpy's
#: global generator, and the same FORM run differed in the ninth digit).
GENZ_SEED = 0


def alphas(points) -> np.ndarray:
    """Unit normals ``alpha_i`` (towards failure) of the design points, ``(m, dim)``."""
    rows = []
    for p in points:
        n = float(np.linalg.norm(p.u))
        if n == 0.0:
            raise ReliabilityError("a design point at the origin has no direction")
        rows.append(p.u / p.beta if p.beta != 0 else p.u / n)
    return np.array(rows)


def _box(r: np.ndarray, idx, lower: np.ndarray, upper: np.ndarray, abseps: float) -> float:
    """``P(lower < Z < upper)`` for ``Z ~ N(0, R[idx, idx])`` (Genz's algorithm)."""
    sub = r[np.ix_(idx, idx)]
    dist = multivariate_normal(
        mean=np.zeros(len(idx)),
        cov=sub,
        allow_singular=True,
        seed=np.random.default_rng(GENZ_SEED),
        abseps=abseps,
        releps=1e-3,
    )
    return float(max(dist.cdf(upper, lower_limit=lower), 0.0))


def _exact_union(b: np.ndarray, single: np.ndarray, r: np.ndarray, abseps: float) -> tuple[float, dict]:
    """``Phi(-beta_1) + sum_{i>1} P(Z_i > beta_i, Z_j <= beta_j for j < i)``."""
    p = float(single[0])
    skipped = 0.0
    for i in range(1, b.size):
        if single[i] <= NEGLIGIBLE_TERM * p:
            # its term is at most Phi(-beta_i): negligible (and the m-dimensional
            # normal integral is the expensive part); kept in the upper bound
            skipped += float(single[i])
            continue
        idx = [i, *range(i)]
        lower = np.array([b[i]] + [-np.inf] * i)
        upper = np.array([np.inf] + list(b[:i]))
        p += _box(r, idx, lower, upper, abseps)
    p = min(p, 1.0)
    return p, {"method": "exact multivariate normal", "bounds": (p, min(p + skipped, 1.0))}


def _ditlevsen(b: np.ndarray, single: np.ndarray, r: np.ndarray, abseps: float) -> tuple[float, dict]:
    """Ditlevsen's bounds from the pairwise intersections; the upper bound is returned."""
    m = b.size
    pij = np.zeros((m, m))
    for i in range(m):
        for j in range(i):
            pij[i, j] = _box(r, [i, j], np.array([b[i], b[j]]), np.array([np.inf, np.inf]), abseps)
    upper = float(single.sum() - sum(pij[i, :i].max() for i in range(1, m)))
    lower = float(single[0] + sum(max(0.0, single[i] - pij[i, :i].sum()) for i in range(1, m)))
    upper = min(upper, 1.0)
    return upper, {"method": "Ditlevsen upper bound", "bounds": (lower, upper)}


def series_system(betas, alphas) -> tuple[float, dict]:
    """``P(union_i {alpha_i . u > beta_i})`` for standard-normal ``u``.

    Exact (``1 - Phi_m(beta; R)``, ``R = alpha alpha^T``) for up to
    ``MAX_EXACT_UNION`` half-spaces, written as
    ``Phi(-beta_1) + sum_{i>1} P(Z_i > beta_i, Z_j <= beta_j for j < i)`` so small
    probabilities keep their digits (a term with ``Phi(-beta_i)`` below
    ``NEGLIGIBLE_TERM`` times the sum so far is skipped and added to the upper bound);
    beyond that, Ditlevsen's bounds, and the upper bound is returned.

    Args:
        betas: ``(m,)`` reliability indices.
        alphas: ``(m, dim)`` unit normals.

    Returns:
        ``p`` and a dict with ``method`` and ``bounds``.
    """
    b = np.asarray(betas, dtype=float).ravel()
    a = np.atleast_2d(np.asarray(alphas, dtype=float))
    if a.shape[0] != b.size:
        raise InvalidParameterError(f"{b.size} betas but {a.shape[0]} alphas")
    order = np.argsort(b)
    b, a = b[order], a[order]
    single = norm.sf(b)
    if b.size == 1:
        p = float(single[0])
        return p, {"method": "single", "bounds": (p, p)}
    r = np.clip(a @ a.T, -1.0, 1.0)
    np.fill_diagonal(r, 1.0)
    abseps = max(1e-6 * single[0], 1e-300)
    if b.size <= MAX_EXACT_UNION:
        return _exact_union(b, single, r, abseps)
    return _ditlevsen(b, single, r, abseps)


def union_of_points(points) -> tuple[float, dict]:
    """The series-system FORM probability of design points (see :func:`series_system`)."""
    return series_system([p.beta for p in points], alphas(points))
