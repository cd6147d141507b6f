"""Saddle-point approximation of Gaussian ball tails (cheap, vectorised).

For ``X ~ N(mean, cov)`` in ``R^k``, :func:`log_ball_exceedance_spa` approximates
``log P(||X|| > r)`` by the Lugannani-Rice formula with Daniels' second-order
correction, at about 1/10 of the cost of the exact tail of
:mod:`pinclear.reliability.gchisq` (one batched eigen-decomposition and a few
vectorised Newton steps). It is used by the exact method
(:mod:`pinclear.reliability.exact`) wherever exactness is not needed (pilots, the
importance decision, the mode search) and as a control variate; it never enters an
answer without its exact correction. :func:`log_spa_gradient_rows` returns the first
derivatives of the same formula in ``mean``, ``cov`` and ``r`` in the same pass (the
exact method's sensitivities, :mod:`pinclear.reliability.sensitivity`).

The formula, its far-tail evaluation and its derivatives (the envelope theorem at the
saddle point, Daleckii-Krein divided differences in the eigen-basis) are written out in
docs/exact_method.md ("Saddle-point tail").
"""

from __future__ import annotations

import math

import numpy as np
from scipy.special import erfcx, log_ndtr, ndtr

from .gchisq import batch_rows, eigen_reduce

__all__ = ["log_ball_exceedance_spa"]

_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)
_SQRT_HALF_PI = math.sqrt(0.5 * math.pi)
_NEWTON_ITERS = 60
_PRE_STEPS = 2
_S_RTOL = 1e-10


def _eigenvalues_3d(a):
    """Eigenvalues ``l1 >= l2 >= l3`` of symmetric ``(B, 3, 3)`` rows by the trigonometric
    formula, and the deviatoric scale ``p`` (``sqrt(tr((A - q I)^2) / 6)``)."""
    a00, a11, a22 = a[:, 0, 0], a[:, 1, 1], a[:, 2, 2]
    a01, a02, a12 = a[:, 0, 1], a[:, 0, 2], a[:, 1, 2]
    q = (a00 + a11 + a22) / 3.0
    b00, b11, b22 = a00 - q, a11 - q, a22 - q
    p = np.sqrt((b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * (a01 * a01 + a02 * a02 + a12 * a12)) / 6.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        det_b = b00 * (b11 * b22 - a12 * a12) - a01 * (a01 * b22 - a12 * a02) + a02 * (a01 * a12 - b11 * a02)
        phi = np.arccos(np.clip(det_b / (2.0 * p**3), -1.0, 1.0)) / 3.0
    l1 = q + 2.0 * p * np.cos(phi)
    l3 = q + 2.0 * p * np.cos(phi + 2.0 * math.pi / 3.0)
    l2 = 3.0 * q - l1 - l3
    return l1, l2, l3, p


def _reduce_3d(mean, cov, r):
    """:func:`pinclear.reliability.gchisq.eigen_reduce` for ``k = 3`` in closed form.

    Eigenvalues ``l1 >= l2 >= l3`` by the trigonometric formula; the squared
    projections of the mean on the extreme eigenvectors by the spectral projectors
    ``P_1 = (A - l2)(A - l3) / ((l1 - l2)(l1 - l3))`` and ``P_3`` likewise, applied
    as vectors (``A mean`` and ``A^2 mean``; no eigenvectors), the middle one as the
    remainder of ``||mean||^2``. Rows that are ill-conditioned for it (close
    eigenvalues, nearly singular or isotropic covariances) go through the LAPACK
    reduction instead.
    """
    a = 0.5 * (cov + np.swapaxes(cov, -1, -2))
    l1, l2, l3, _ = _eigenvalues_3d(a)
    u1 = np.einsum("bij,bj->bi", a, mean)  # A m
    u2 = np.einsum("bij,bj->bi", a, u1)  # A^2 m
    with np.errstate(divide="ignore", invalid="ignore"):
        y1 = u2 - (l2 + l3)[:, None] * u1 + (l2 * l3)[:, None] * mean  # (l1-l2)(l1-l3) P_1 m
        y3 = u2 - (l1 + l2)[:, None] * u1 + (l1 * l2)[:, None] * mean
        m1 = np.einsum("bi,bi->b", y1, y1) / ((l1 - l2) * (l1 - l3)) ** 2
        m3 = np.einsum("bi,bi->b", y3, y3) / ((l3 - l1) * (l3 - l2)) ** 2
        norm2 = np.einsum("bi,bi->b", mean, mean)
        ok = (
            (l1 - l2 > 1e-3 * l1)
            & (l2 - l3 > 1e-3 * l1)
            & (l3 > 1e-6 * l1)
            & np.isfinite(l1 + l3 + m1 + m3)
            & (m1 + m3 <= norm2 * (1.0 + 1e-9) + 1e-300)
        )
    lam = np.stack([l3, l2, l1], axis=1)
    scale = np.where(ok, l1, 1.0)
    omega = np.stack([m3, np.maximum(norm2 - m1 - m3, 0.0), m1], axis=1) / scale[:, None]
    lam = lam / scale[:, None]
    x = r * r / scale
    degenerate = np.zeros(mean.shape[0], dtype=bool)
    bad = np.flatnonzero(~ok)
    if bad.size:
        lam_b, omega_b, x_b, deg_b, _ = eigen_reduce(mean[bad], cov[bad], r[bad])
        lam[bad], omega[bad], x[bad], degenerate[bad] = lam_b, omega_b, x_b, deg_b
    return lam, omega, x, degenerate, norm2


def _cumulants(s, lam, omega):
    """``K, K', K'', K''', K''''`` of ``Q`` at real ``s`` (rows of ``lam``, ``omega``)."""
    w = 1.0 - 2.0 * lam * s[:, None]
    inv = 1.0 / w
    li = lam * inv  # l = lam / w
    oi = omega * inv * inv  # o = omega / w^2
    k0 = (-0.5 * np.log(w) + omega * inv * s[:, None]).sum(axis=1)
    li2 = li * li
    # K' = sum l + o, K'' = sum 2 l (l + 2 o), K''' = sum 8 l^2 (l + 3 o), K'''' = 48 l^3 (l + 4 o)
    return (
        k0,
        (li + oi).sum(axis=1),
        (2.0 * li * (li + 2.0 * oi)).sum(axis=1),
        (8.0 * li2 * (li + 3.0 * oi)).sum(axis=1),
        (48.0 * li2 * li * (li + 4.0 * oi)).sum(axis=1),
    )


def _k12(s, lam, omega):
    """``K'(s)`` and ``K''(s)``."""
    inv = 1.0 / (1.0 - 2.0 * lam * s[:, None])
    li = lam * inv
    oi = omega * inv * inv
    return (li + oi).sum(axis=1), (2.0 * li * (li + 2.0 * oi)).sum(axis=1)


def _saddle(lam, omega, x):
    """Root of ``K'(s) = x`` (Newton from an upper bound, kept above the root).

    Converged to a relative step of ``_S_RTOL``: the tail depends on ``s`` through
    ``w`` (stationary at the root: second order) and ``u`` (first order), so the
    approximation is unchanged to ~1e-10 relative.
    """
    upper = x > (lam + omega).sum(axis=1)  # x > E[Q]: s_hat > 0
    # K'(s) >= a / w1 + b / w1^2 (w1 = 1 - 2 s, max lam = 1): a bound s_hat <= (1 - w*) / 2
    a = np.where(upper, lam[:, -1], lam.sum(axis=1))
    b = np.where(upper, omega[:, -1], omega.sum(axis=1))
    w_star = (a + np.sqrt(a * a + 4.0 * b * x)) / (2.0 * x)
    s = np.minimum(0.5 * (1.0 - w_star), 0.5 * (1.0 - 1e-300))
    inv_sqrt_x = 1.0 / np.sqrt(x)
    k1, k2 = _k12(s, lam, omega)
    for _ in range(_PRE_STEPS):
        # Newton on K'(s)^(-1/2) (linear in s near a double pole), kept only if it
        # stays above the root, so the plain Newton steps below start close
        trial = s + 2.0 * (1.0 - np.sqrt(k1) * inv_sqrt_x) * k1 / k2
        with np.errstate(divide="ignore", invalid="ignore"):
            t1, t2 = _k12(trial, lam, omega)
        good = (trial <= s) & (t1 >= x) & (t2 > 0.0) & np.isfinite(t1)
        s = np.where(good, trial, s)
        k1 = np.where(good, t1, k1)
        k2 = np.where(good, t2, k2)
    # K' is convex and increasing: from above the root, Newton decreases monotonically;
    # rows leave the iteration once converged (when that halves the work)
    out = s
    rows = np.arange(s.size)
    for _ in range(_NEWTON_ITERS):
        step = np.maximum(k1 - x, 0.0) / k2
        s = s - step
        active = step > _S_RTOL * np.maximum(np.abs(s), 1e-8)
        n_active = int(np.count_nonzero(active))
        if n_active == 0:
            break
        if 2 * n_active <= active.size:
            out[rows] = s
            rows, s, lam, omega, x = rows[active], s[active], lam[active], omega[active], x[active]
        k1, k2 = _k12(s, lam, omega)
    out[rows] = s
    return out


def _log_lr(lam, omega, x):
    """Log upper tail of ``Q`` at ``x > 0`` (scaled ``lam``, max 1) by the SPA."""
    s = _saddle(lam, omega, x)
    k0, _, k2, k3, k4 = _cumulants(s, lam, omega)
    arg = np.maximum(2.0 * (s * x - k0), 0.0)
    w = np.sign(s) * np.sqrt(arg)
    u = s * np.sqrt(k2)
    l3 = k3 / k2**1.5
    l4 = k4 / (k2 * k2)
    out = np.empty_like(x)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        first = 1.0 / u - 1.0 / w
        second = (l4 / 8.0 - 5.0 * l3 * l3 / 24.0) / u - l3 / (2.0 * u * u) - 1.0 / u**3 + 1.0 / w**3
        bracket = first + np.where(np.abs(w) >= 1.0, second, 0.0)
        log_pdf = -0.5 * w * w - _HALF_LOG_2PI
        # far upper tail: log phi(w) + log(Mills(w) + bracket)
        mills = _SQRT_HALF_PI * erfcx(w / math.sqrt(2.0))
        tail = log_pdf + np.log(mills + bracket)
        bulk = np.log(ndtr(-w) + np.exp(log_pdf) * bracket)
    out = np.where(w > 1.0, tail, bulk)
    # near the mean (w ~ 0): the limit of the first-order formula
    near = np.abs(w) < 1e-3
    if np.any(near):
        _, _, c2, c3, _ = _cumulants(np.zeros(int(near.sum())), lam[near], omega[near])
        out[near] = np.log(0.5 - c3 / c2**1.5 / (6.0 * math.sqrt(2.0 * math.pi)))
    # breakdown (non-positive bracket sum, never seen on end-effector cases): Phi(-w)
    bad = ~np.isfinite(out)
    if np.any(bad):
        out[bad] = log_ndtr(-w[bad])
    return np.minimum(out, 0.0)


def log_ball_exceedance_spa(mean, cov, radius) -> np.ndarray:
    """Saddle-point approximation of ``log P(||X|| > r)``, ``X ~ N(mean, cov)``.

    Args:
        mean: Means ``(..., k)`` (any ``k``; 3 for an end-effector error, in [m] or
            [rad]).
        cov: Covariances ``(..., k, k)``, symmetric positive semi-definite (singular
            and zero allowed: zero gives the indicator of ``||mean|| > r``).
        radius: Radius ``r >= 0`` (e.g. ``e_max``), broadcast against the batch.

    Returns:
        Approximate log probabilities of the broadcast batch shape (``0`` where the
        constant part alone exceeds the ball, ``-inf`` where the probability is 0).

    Raises:
        InvalidParameterError: shapes that do not match, non-finite values, a
            negative radius or a clearly indefinite covariance.
    """
    mean, cov, r, batch = batch_rows(mean, cov, radius)
    return log_spa_rows(mean, cov, r).reshape(batch)


def log_spa_rows(mean: np.ndarray, cov: np.ndarray, r: np.ndarray) -> np.ndarray:
    """:func:`log_ball_exceedance_spa` without input checks, for rows ``(B, k)``,
    ``(B, k, k)``, ``(B,)`` of finite values (internal callers that built them)."""
    n = mean.shape[0]
    out = np.empty(n)
    if n == 0:
        return out
    # the closed form pays off on large batches only (LAPACK is cheaper on a few rows)
    reduce = _reduce_3d if mean.shape[1] == 3 and n >= 256 else eigen_reduce
    lam, omega, x, degenerate, norm2 = reduce(mean, cov, r)
    out[degenerate] = np.where(norm2[degenerate] > r[degenerate] ** 2, 0.0, -np.inf)
    sure = ~degenerate & (x <= 0.0)
    out[sure] = 0.0
    todo = np.flatnonzero(~degenerate & ~sure)
    if todo.size == n:
        out[:] = _log_lr(lam, omega, x)
    elif todo.size:
        out[todo] = _log_lr(lam[todo], omega[todo], x[todo])
    return out


# --- first derivatives of the saddle-point tail (one pass, no differencing) -----------
#
# In the eigen-basis of ``cov`` (eigenvalues ``lam``, mean coordinates ``m``) every
# cumulant at a fixed ``s`` is ``K_j(s) = sum_i f_j(lam_i) + g_j(lam_i) m_i^2`` with
# ``f_j' = g_j``, so ``dK_j/dmean = V (2 g_j m)`` and ``dK_j/dcov = V (diag g_j +
# g_j[lam_i, lam_k] m_i m_k) V^T`` (Daleckii-Krein; ``g[., .]`` the divided difference).
# With ``v = 1 - 2 lam s``:
#   g_0 = s / v, g_1 = 1 / v^2, g_2 = 4 lam / v^3, g_3 = 24 lam^2 / v^4, g_4 = 192 lam^3 / v^5.


def _weighted_partials(alpha, s, lam, m):
    """``sum_j alpha_j dK_j/dmean|_s`` and ``sum_j alpha_j dK_j/dcov|_s`` in the eigen-basis.

    With ``q = 1 / v`` the divided differences of ``q^n`` are ``2 s q_i q_k h_{n-1}(q_i,
    q_k)`` (``h`` the complete homogeneous polynomials, all terms positive: no
    cancellation however close the eigenvalues), and those of ``lam^a q^n`` follow by
    the product rule.
    """
    sv = s[:, None]
    q = 1.0 / (1.0 - 2.0 * lam * sv)
    q2 = q * q
    q3, q4 = q2 * q, q2 * q2
    q5 = q4 * q
    a0, a1, a2, a3, a4 = (x[:, None] for x in alpha)
    ga = a0 * sv * q + a1 * q2 + 4.0 * a2 * lam * q3 + 24.0 * a3 * lam**2 * q4 + 192.0 * a4 * lam**3 * q5
    k = lam.shape[1]
    iu, ku = np.triu_indices(k)  # the upper triangle: the divided differences are symmetric
    qi, qk, li, lk = q[:, iu], q[:, ku], lam[:, iu], lam[:, ku]
    qk2 = qk * qk
    qk3 = qk2 * qk
    h1 = qi + qk
    h2 = qi * h1 + qk2
    h3 = qi * h2 + qk3
    h4 = qi * h3 + qk2 * qk2
    b0, b1, b2, b3, b4 = (x[:, None] for x in alpha)
    dd = (2.0 * sv * qi * qk) * (
        b0 * sv + b1 * h1 + 4.0 * b2 * li * h2 + 24.0 * b3 * li * li * h3 + 192.0 * b4 * li**3 * h4
    )
    dd += qk3 * (4.0 * b2 + qk * (24.0 * b3 * (li + lk) + 192.0 * b4 * (li * li + li * lk + lk * lk) * qk))
    upper = dd * m[:, iu] * m[:, ku]
    grad_s = np.empty((lam.shape[0], k, k))
    grad_s[:, iu, ku] = upper
    grad_s[:, ku, iu] = upper
    grad_s[:, np.arange(k), np.arange(k)] += ga
    return 2.0 * ga * m, grad_s


def _lr_coefficients(s, x, lam, omega):
    """Value of :func:`_log_lr` and the coefficients ``alpha_j`` of ``d log p = sum_j
    alpha_j dK_j|_s`` (``(5, B)``, the fixed-``s`` partials) plus ``d log p / dx``.

    The saddle moves with the parameters (``ds = -dK_1|_s / K''``) but ``w`` does not
    feel it (``w dw = s dx - dK_0|_s``: the envelope theorem); ``u``, ``l3``, ``l4``
    follow by the chain rule through ``K'' ... K^(5)``. With ``P = Phi(-w) + phi(w) B``
    (``B`` the bracket), ``d log P = (-(1 + w B) dw + dB) / (Mills(w) + B)``.
    """
    k0, _, k2, k3, k4 = _cumulants(s, lam, omega)
    inv = 1.0 / (1.0 - 2.0 * lam * s[:, None])
    li = lam * inv
    k5 = (384.0 * li**5 + 1920.0 * omega * inv * inv * li**4).sum(axis=1)
    arg = np.maximum(2.0 * (s * x - k0), 0.0)
    w = np.sign(s) * np.sqrt(arg)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        rk2 = np.sqrt(k2)
        u = s * rk2
        l3, l4 = k3 / k2**1.5, k4 / (k2 * k2)
        second = np.abs(w) >= 1.0
        d = second.astype(float)
        c34 = l4 / 8.0 - 5.0 * l3 * l3 / 24.0
        bracket = 1.0 / u - 1.0 / w + d * (c34 / u - l3 / (2.0 * u * u) - 1.0 / u**3 + 1.0 / w**3)
        log_pdf = -0.5 * w * w - _HALF_LOG_2PI
        mills = _SQRT_HALF_PI * erfcx(w / math.sqrt(2.0))
        value = np.where(
            w > 1.0, log_pdf + np.log(mills + bracket), np.log(ndtr(-w) + np.exp(log_pdf) * bracket)
        )
        gb = 1.0 / (mills + bracket)
        c_w = gb * (-(1.0 + w * bracket) + 1.0 / w**2 - d * 3.0 / w**4)
        c_u = gb * (-1.0 / u**2 + d * (-c34 / u**2 + l3 / u**3 + 3.0 / u**4))
        c_3 = gb * d * (-5.0 * l3 / (12.0 * u) - 1.0 / (2.0 * u * u))
        c_4 = gb * d / (8.0 * u)
        e2 = c_u * s / (2.0 * rk2) - 1.5 * c_3 * l3 / k2 - 2.0 * c_4 * l4 / k2
        e3, e4 = c_3 / k2**1.5, c_4 / (k2 * k2)
        e_s = c_u * rk2 + e2 * k3 + e3 * k4 + e4 * k5
        alpha = np.stack([-c_w / w, -e_s / k2, e2, e3, e4])
        d_x = c_w * s / w + e_s / k2
    return value, w, alpha, d_x


def _lr_branches(value, s, w, alpha, d_x, lam, omega):
    """The near-mean limit, the breakdown fallback and the clip of :func:`_log_lr`, with
    their derivatives (in place on ``value``, ``alpha``, ``d_x``)."""
    near = np.abs(w) < 1e-3
    if np.any(near):
        _, _, c2, c3, _ = _cumulants(np.zeros(int(near.sum())), lam[near], omega[near])
        l3 = c3 / c2**1.5
        c = 1.0 / (6.0 * math.sqrt(2.0 * math.pi))
        value[near] = np.log(0.5 - l3 * c)
        c3n = -c / (0.5 - l3 * c)
        alpha[:, near] = 0.0
        alpha[2, near] = -1.5 * c3n * l3 / c2
        alpha[3, near] = c3n / c2**1.5
        d_x[near] = 0.0
    bad = ~np.isfinite(value)
    if np.any(bad):
        value[bad] = log_ndtr(-w[bad])
        with np.errstate(divide="ignore", invalid="ignore"):
            c_w = -1.0 / (_SQRT_HALF_PI * erfcx(w[bad] / math.sqrt(2.0)))
        alpha[:, bad] = 0.0
        alpha[0, bad] = -c_w / w[bad]
        d_x[bad] = c_w * s[bad] / w[bad]
    clip = value > 0.0
    value[clip] = 0.0
    alpha[:, clip] = 0.0
    d_x[clip] = 0.0
    return near


def _unit_null_vector(a, lam):
    """A unit vector of the null space of ``a - lam I`` (rows ``(B, 3, 3)``): the longest
    cross product of two of its rows, and its squared length."""
    m = a - lam[:, None, None] * np.eye(3)
    cands = np.stack(
        [np.cross(m[:, 0], m[:, 1]), np.cross(m[:, 0], m[:, 2]), np.cross(m[:, 1], m[:, 2])], axis=1
    )
    norm2 = np.einsum("bki,bki->bk", cands, cands)
    best = np.argmax(norm2, axis=1)
    rows = np.arange(a.shape[0])
    top = norm2[rows, best]
    with np.errstate(divide="ignore", invalid="ignore"):
        return cands[rows, best] / np.sqrt(top)[:, None], top


def _eigh_3d(sym):
    """``np.linalg.eigh`` of symmetric ``(B, 3, 3)`` rows in closed form: the eigenvalues
    of :func:`_reduce_3d`, the extreme eigenvectors as null vectors of ``A - lam I``
    (cross products), the middle one their cross product. Rows with eigenvalues closer
    than ``1e-3`` of the largest (where the null vectors lose digits) go to LAPACK."""
    l1, l2, l3, _ = _eigenvalues_3d(sym)
    v1, n1 = _unit_null_vector(sym, l1)
    v3, n3 = _unit_null_vector(sym, l3)
    scale = np.maximum(np.abs(l1), np.abs(l3))
    with np.errstate(invalid="ignore"):
        ok = (
            (l1 - l2 > 1e-3 * scale)
            & (l2 - l3 > 1e-3 * scale)
            & (np.minimum(n1, n3) > 1e-12 * scale**4)
            & np.isfinite(l1 + l3 + n1 + n3)
        )
    lam = np.stack([l3, l2, l1], axis=1)
    vec = np.stack([v3, np.cross(v3, v1), v1], axis=2)
    bad = np.flatnonzero(~ok)
    if bad.size:
        lam[bad], vec[bad] = np.linalg.eigh(sym[bad])
    return lam, vec


def _spa_eigen(mean, cov, r):
    """Eigen-reduction with the eigenvectors kept: ``lam, m`` scaled by the largest
    eigenvalue ``c`` (``lam < 64 eps`` set to zero), ``V``, ``c`` and the
    :func:`~pinclear.reliability.gchisq.eigen_reduce` form ``(omega, x)``."""
    sym = 0.5 * (cov + np.swapaxes(cov, -1, -2))
    lam, vec = _eigh_3d(sym) if mean.shape[1] == 3 and mean.shape[0] >= 256 else np.linalg.eigh(sym)
    top = lam[:, -1]
    degenerate = top <= 0.0
    c = np.where(degenerate, 1.0, top)
    lam = np.clip(lam / c[:, None], 0.0, None)
    m = np.einsum("bji,bj->bi", vec, mean) / np.sqrt(c)[:, None]
    zero = lam < 64.0 * np.finfo(float).eps
    lam = np.where(zero, 0.0, lam)
    omega = np.where(zero, 0.0, m * m)
    x = r * r / c - np.sum(np.where(zero, m * m, 0.0), axis=1)
    return lam, m, vec, c, omega, x, degenerate


def log_spa_gradient_rows(mean: np.ndarray, cov: np.ndarray, r: np.ndarray):
    """:func:`log_spa_rows` and its first derivatives, in one pass (rows as there).

    Returns:
        ``(log p (B,), d log p / d mean (B, k), d log p / d cov (B, k, k), d log p / dr
        (B,))``: the derivative in ``cov`` is the symmetric matrix ``G`` with ``d log p =
        tr(G dcov)`` for symmetric ``dcov``. Exactly the derivatives of the formula
        :func:`log_spa_rows` evaluates, branch by branch (zero where it is constant:
        rows sure to fail, zero covariances, and within ``|w| < 1e-3`` in ``r``); the
        value agrees with :func:`log_spa_rows` to rounding (it is evaluated on a LAPACK
        eigen-reduction).
    """
    n, k = mean.shape
    out = np.zeros(n)
    d_mean = np.zeros((n, k))
    d_cov = np.zeros((n, k, k))
    d_r = np.zeros(n)
    if n == 0:
        return out, d_mean, d_cov, d_r
    lam, m, vec, c, omega, x, degenerate = _spa_eigen(mean, cov, r)
    norm2 = np.einsum("bi,bi->b", mean, mean)
    out[degenerate] = np.where(norm2[degenerate] > r[degenerate] ** 2, 0.0, -np.inf)
    todo = np.flatnonzero(~degenerate & (x > 0.0))
    if todo.size == 0:
        return out, d_mean, d_cov, d_r
    rows: np.ndarray | slice = todo
    if todo.size < n:
        lam, m, vec, c, omega, x = lam[todo], m[todo], vec[todo], c[todo], omega[todo], x[todo]
        r = r[todo]
    else:
        rows = slice(None)
    s = _saddle(lam, omega, x)
    value, w, alpha, d_x = _lr_coefficients(s, x, lam, omega)
    near = _lr_branches(value, s, w, alpha, d_x, lam, omega)
    s = np.where(near, 0.0, s)
    grad_m, grad_s = _weighted_partials(alpha, s, lam, m)
    out[rows] = value
    d_mean[rows] = (vec @ grad_m[:, :, None])[:, :, 0] / np.sqrt(c)[:, None]
    d_cov[rows] = (vec @ grad_s @ np.swapaxes(vec, -1, -2)) / c[:, None, None]
    d_r[rows] = d_x * 2.0 * r / c
    return out, d_mean, d_cov, d_r
