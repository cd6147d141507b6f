"""Gaussian mass outside (and inside) a ball: generalised chi-square tails.

For ``X ~ N(mean, cov)`` in ``R^k``, :func:`ball_exceedance` returns
``P(||X|| > r)`` and :func:`ball_probability` returns ``P(||X|| <= r)``, both with a
*relative* accuracy close to machine precision everywhere, including the far tails
(``1e-300`` and below, reported through :func:`log_ball_exceedance`), vectorised over
any batch shape. This is the conditional failure probability of the exact method
(:mod:`pinclear.reliability.exact`): given the clearance angles the end-effector error
is Gaussian.

The smaller tail is a Laplace (Bromwich) inversion of the cumulant generating function
of ``Q = ||X||^2`` taken along the steepest-descent path through the saddle point,
traced by Newton continuation and summed by the trapezoidal rule with step halving;
the other is its complement. docs/exact_method.md (section 2) derives it, gives its
accuracy and says why not the alternatives (the vertical line, Imhof, Davies, fixed
contours).
"""

from __future__ import annotations

import math

import numpy as np

from .._validate import real
from ..errors import InvalidParameterError

__all__ = [
    "ball_exceedance",
    "ball_probability",
    "batch_rows",
    "eigen_reduce",
    "log_ball_exceedance",
    "log_ball_tails",
]

_EPS = np.finfo(float).eps
#: Eigenvalues below this fraction of the largest are treated as exactly zero.
_ZERO_EIG = 64.0 * _EPS
#: Default target relative error of the tails.
DEFAULT_RTOL = 1e-14
#: Smallest node spacing of the rule before a row is reported as not converged.
_H_MIN = 1.0 / 256.0
_NEWTON_ITERS = 30


def batch_rows(mean, cov, radius):
    """Checked inputs flattened to rows: ``(mean (B, k), cov (B, k, k), r (B,), batch shape)``.

    Raises:
        InvalidParameterError: shapes that do not broadcast, non-finite values or a
            negative radius.
    """
    mean = np.asarray(mean, dtype=float)
    cov = np.asarray(cov, dtype=float)
    if mean.ndim < 1:
        raise InvalidParameterError(f"mean must have shape (..., k); got a scalar {mean!r}")
    k = mean.shape[-1]
    if cov.shape[-2:] != (k, k):
        raise InvalidParameterError(
            f"cov has shape {cov.shape}; expected (..., {k}, {k}) to match mean {mean.shape}"
        )
    try:
        batch = np.broadcast_shapes(mean.shape[:-1], cov.shape[:-2], np.shape(radius))
    except ValueError:
        raise InvalidParameterError(
            f"mean {mean.shape}, cov {cov.shape} and radius {np.shape(radius)} do not broadcast"
        ) from None
    r = np.broadcast_to(np.asarray(radius, dtype=float), batch).ravel()
    if not np.all(np.isfinite(r)) or np.any(r < 0.0):
        raise InvalidParameterError(f"radius must be finite and >= 0; got {radius!r}")
    mean = np.broadcast_to(mean, batch + (k,)).reshape(-1, k)
    cov = np.broadcast_to(cov, batch + (k, k)).reshape(-1, k, k)
    if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(cov))):
        raise InvalidParameterError("mean and cov must be finite")
    return mean, cov, r, batch


def eigen_reduce(mean, cov, r):
    """Eigen-reduction to ``(lam, omega, x)`` scaled so that ``max lam = 1``.

    Returns ``lam (B, k)``, ``omega (B, k)`` (``m_i^2``, zero where ``lam_i = 0``),
    ``x (B,)`` (``r^2`` minus the constant part, scaled), and the mask of rows whose
    covariance is zero.
    """
    sym = 0.5 * (cov + np.swapaxes(cov, -1, -2))
    lam, vec = np.linalg.eigh(sym)
    top = lam[:, -1]
    spread = np.max(np.abs(sym), axis=(-1, -2))
    if np.any(lam[:, 0] < -1e-8 * np.maximum(spread, np.finfo(float).tiny)):
        bad = int(np.argmax(lam[:, 0] < -1e-8 * spread))
        raise InvalidParameterError(
            f"cov must be positive semi-definite; batch item {bad} has eigenvalue "
            f"{lam[bad, 0]:.3e} (largest {top[bad]:.3e})"
        )
    m = np.einsum("bji,bj->bi", vec, mean)
    degenerate = top <= 0.0
    scale = np.where(degenerate, 1.0, top)
    lam = np.clip(lam / scale[:, None], 0.0, None)
    m2 = m * m / scale[:, None]
    zero = lam < _ZERO_EIG
    offset = np.sum(np.where(zero, m2, 0.0), axis=1)
    omega = np.where(zero, 0.0, m2)
    lam = np.where(zero, 0.0, lam)
    x = r * r / scale - offset
    return lam, omega, x, degenerate, np.sum(m * m, axis=1)


def _phi_derivatives(s, lam, omega, x):
    """``phi'(s)`` and ``phi''(s)`` for ``phi = K(s) - s x - log|s|`` (real ``s``)."""
    w = 1.0 - 2.0 * lam * s[:, None]
    d1 = np.sum(lam / w + omega / w**2, axis=1) - x - 1.0 / s
    d2 = np.sum(2.0 * lam**2 / w**2 + 4.0 * lam * omega / w**3, axis=1) + 1.0 / s**2
    return d1, d2


def _saddle(lam, omega, x, upper):
    """Saddle point ``c`` of ``phi`` (safeguarded Newton on a bracket), vectorised."""
    b = lam.shape[0]
    lo = np.empty(b)
    hi = np.empty(b)
    # upper tail: c in (0, 1/2) since max lam = 1
    lo[upper] = 0.0
    hi[upper] = 0.5
    # lower tail: phi' < 0 at -(A + sqrt(A^2 + 4 x B)) / (2 x)
    low = ~upper
    if np.any(low):
        k_eff = np.count_nonzero(lam[low] > 0.0, axis=1)
        a_ = 0.5 * k_eff + 1.0
        with np.errstate(divide="ignore", invalid="ignore"):
            b_ = np.sum(np.where(lam[low] > 0.0, omega[low] / (4.0 * lam[low] ** 2), 0.0), axis=1)
        xl = x[low]
        lo[low] = -1.01 * (a_ + np.sqrt(a_ * a_ + 4.0 * xl * b_)) / (2.0 * xl) - 1e-300
        hi[low] = 0.0
    s = 0.5 * (lo + hi)
    active = np.ones(b, dtype=bool)
    for _ in range(200):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        si = s[idx]
        d1, d2 = _phi_derivatives(si, lam[idx], omega[idx], x[idx])
        neg = d1 < 0.0
        lo[idx] = np.where(neg, si, lo[idx])
        hi[idx] = np.where(neg, hi[idx], si)
        newton = si - d1 / d2
        converged = np.abs(newton - si) <= 4.0 * _EPS * np.abs(si)
        inside = (newton > lo[idx]) & (newton < hi[idx])
        new = np.where(inside, newton, np.where(converged, si, 0.5 * (lo[idx] + hi[idx])))
        s[idx] = new
        width = hi[idx] - lo[idx]
        done = converged | (width <= 4.0 * _EPS * np.abs(new)) | (d1 == 0.0)
        active[idx[done]] = False
    return s


def log_ball_tails(mean, cov, radius, *, rtol: float = DEFAULT_RTOL) -> tuple[np.ndarray, np.ndarray]:
    """Natural logs of ``P(||X|| > r)`` and ``P(||X|| <= r)`` for ``X ~ N(mean, cov)``.

    Args:
        mean: Means ``(..., k)``.
        cov: Covariances ``(..., k, k)``, symmetric positive semi-definite (singular
            and exactly zero allowed).
        radius: Ball radius ``r`` (``>= 0``), broadcast against the batch shape.
        rtol: Target relative error of both probabilities (``1e-15 .. 1e-2``);
            larger values are cheaper (fewer quadrature nodes).

    Returns:
        ``(log_upper, log_lower)``, each of the broadcast batch shape; ``-inf`` where
        a probability is exactly zero (zero covariance, or a ball that the support
        cannot reach).

    Raises:
        InvalidParameterError: shapes that do not match, non-finite values, a
            negative radius or a covariance with a clearly negative eigenvalue.
    """
    mean, cov, r, batch = batch_rows(mean, cov, radius)
    rtol = real("rtol", rtol, low=1e-15, high=1e-2)
    n = mean.shape[0]
    log_up = np.empty(n)
    log_lo = np.empty(n)
    if n == 0:
        return log_up.reshape(batch), log_lo.reshape(batch)
    lam, omega, x, degenerate, norm2 = eigen_reduce(mean, cov, r)
    # deterministic rows: indicator of ||mean|| > r
    det_out = norm2 > r * r
    log_up[degenerate] = np.where(det_out[degenerate], 0.0, -np.inf)
    log_lo[degenerate] = np.where(det_out[degenerate], -np.inf, 0.0)
    # the constant part alone exceeds the radius: certain exceedance
    sure = ~degenerate & (x <= 0.0)
    log_up[sure] = 0.0
    log_lo[sure] = -np.inf
    todo = np.flatnonzero(~degenerate & ~sure)
    if todo.size:
        lu, ll = _tails(lam[todo], omega[todo], x[todo], rtol)
        log_up[todo] = lu
        log_lo[todo] = ll
    return log_up.reshape(batch), log_lo.reshape(batch)


def _tails(lam, omega, x, rtol):
    """Log upper and lower tails of ``Q`` at ``x > 0`` for scaled ``lam`` (max 1)."""
    upper = x > np.sum(lam + omega, axis=1)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        c = _saddle(lam, omega, x, upper)
        log_direct = _contour(lam, omega, x, c, upper, rtol)
    other = np.log1p(-np.exp(np.minimum(log_direct, 0.0)))
    log_up = np.where(upper, log_direct, other)
    log_lo = np.where(upper, other, log_direct)
    return log_up, log_lo


def _path_coefficients(lam, omega, x, c, wc):
    """Per-row constants of ``D`` along the path: ``(2 a, a, b, x, c)``, ``a = lam / wc``,
    ``b = omega / wc^2`` with ``wc = 1 - 2 lam c``."""
    a = lam / wc
    return 2.0 * a, a, omega / (wc * wc), x, c


def _d01(coef, t):
    """``D(t) = L(c + t) - phi(c)`` and ``D'(t)``, complex ``(B,)``, and the pieces of ``D''``.

    With ``g_i = 1 / (1 - 2 a_i t)``::

        D  = sum_i [-1/2 log(1 - 2 a_i t) + b_i t g_i] - t x - log(1 + t / c)
        D' = sum_i g_i (a_i + b_i g_i) - x - 1 / (c + t)

    Each logarithm is taken on its principal branch (real part from the moduli,
    imaginary part from ``arctan2``: numpy's complex log is slower). Only the absolute
    error of ``D`` matters (it enters through ``exp(D)``), so ``log(1 + z)`` needs no
    special care for small ``z``.
    """
    beta, a, b, x, c = coef
    bt = beta * t[:, None]
    g = 1.0 / (1.0 - bt)
    bg = b * g
    re, im = 1.0 - bt.real, bt.imag  # 1 - 2 a t = re - i im
    u = 1.0 + t / c
    d0 = (
        -0.25 * np.log(np.prod(re * re + im * im, axis=1))
        - 0.5 * np.log(u.real * u.real + u.imag * u.imag)
        + 1j * (0.5 * np.arctan2(im, re).sum(axis=1) - np.arctan2(u.imag, u.real))
        + (bg * t[:, None]).sum(axis=1)
        - t * x
    )
    inv_s = 1.0 / (c + t)
    d1 = (g * (a + bg)).sum(axis=1) - x - inv_s
    return d0, d1, g, inv_s


def _d2(coef, g, inv_s):
    """``D'' = sum_i 2 a_i g_i^2 (a_i + 2 b_i g_i) + 1 / (c + t)^2`` from :func:`_d01`'s pieces
    (``g_i' = 2 a_i g_i^2``)."""
    _, a, b, _, _ = coef
    agg = a * g * g
    return (2.0 * agg * (a + 2.0 * b * g)).sum(axis=1) + inv_s * inv_s


def _rule(rtol: float) -> tuple[float, float, float]:
    """First step, half-length and refinement threshold of the rule for ``rtol``.

    The trapezoidal rule converges like ``exp(-2 pi d / h)``, so when the rules with
    steps ``2h`` and ``h`` agree to ``max(rtol, 1e-8)`` the finer one is good to
    ``rtol`` (calibrated on random generalised chi-square tails, see the tests).
    """
    v_max = math.sqrt(2.0 * math.log(1e3 / rtol))
    refine = max(rtol, 1e-8)
    h = 0.125 if rtol < 1e-7 else (0.25 if rtol < 1e-4 else 0.5)
    return h, v_max, refine


def _contour(lam, omega, x, c, upper, rtol):
    """Log of the tail selected by ``upper``, integrated along the steepest-descent path.

    The path through the saddle ``c`` on which ``L(s) = phi(c) - v^2 / 2`` (real) is
    traced by Newton continuation in ``v`` (upper half plane, so every logarithm
    stays on its principal branch); then
    ``P = exp(phi(c)) / pi * int_0^inf exp(-v^2/2) Im s'(v) dv`` by the trapezoidal
    rule, whose integrand is analytic and non-oscillating: no cancellation. The
    first pass traces the nodes one after the other; rows where the rules with steps
    ``h`` and ``2h`` disagree get the midpoints of their nodes (step ``h / 2``), all at
    once, each from the cubic Hermite interpolant of its two neighbours on the path.
    Rows that fail (never seen in testing) come back as NaN.
    """
    wc = 1.0 - 2.0 * lam * c[:, None]
    k_c = (-0.5 * np.log(wc) + omega * c[:, None] / wc).sum(axis=1)
    phi_c = k_c - c * x - np.log(np.abs(c))
    d2_c = (2.0 * lam**2 / wc**2 + 4.0 * lam * omega / wc**3).sum(axis=1) + 1.0 / c**2
    total = np.full(lam.shape[0], np.nan)
    h, v_max, refine = _rule(rtol)
    fine, coarse, ok, nodes, slopes = _trapezoid_path(lam, omega, x, c, wc, d2_c, h, v_max, rtol)
    rows = np.arange(lam.shape[0])
    while True:
        agree = np.abs(fine - coarse) <= refine * np.abs(fine)
        keep = (agree & ok) | (h <= _H_MIN)
        total[rows[keep]] = np.where(ok[keep], fine[keep], np.nan)
        redo = ~keep
        if not np.any(redo):
            break
        rows, nodes, slopes, coarse = rows[redo], nodes[redo], slopes[redo], fine[redo]
        mid_sum, mid_ok, mid_z, mid_slope = _midpoints(
            lam[rows], omega[rows], x[rows], c[rows], wc[rows], nodes, slopes, h, rtol
        )
        h *= 0.5
        fine = 0.5 * coarse + h * mid_sum
        ok = ok[redo] & mid_ok
        nodes = _interleave(nodes, mid_z)
        slopes = _interleave(slopes, mid_slope)
    with np.errstate(divide="ignore", invalid="ignore"):
        return (
            np.where(total > 0.0, np.log(total / math.pi), np.where(np.isnan(total), np.nan, -np.inf)) + phi_c
        )


def _interleave(nodes, mids):
    """Nodes ``(B, J + 1)`` and their midpoints ``(B, J)`` in path order ``(B, 2 J + 1)``."""
    out = np.empty((nodes.shape[0], 2 * nodes.shape[1] - 1), dtype=nodes.dtype)
    out[:, 0::2] = nodes
    out[:, 1::2] = mids
    return out


def _newton_on_path(coef, z, target, tol, polish=False):
    """Newton for ``D(z) = target`` from ``z`` (rows of ``coef``).

    Returns ``z`` and ``D``, ``D'``, ``D''`` there. Iterates until
    ``|D - target| <= tol``; ``polish`` adds one step at every row (an error of
    ``~tol^2`` instead of ``~tol``: for the tightest ``rtol``).
    """
    d0, d1, g, inv_s = _d01(coef, z)
    todo = np.arange(z.shape[0]) if polish else np.flatnonzero(np.abs(d0 - target) > tol)
    for _ in range(_NEWTON_ITERS):
        if todo.size == 0:
            break
        z[todo] -= (d0[todo] - target[todo]) / d1[todo]
        e0, e1, eg, es = _d01(tuple(q[todo] for q in coef), z[todo])
        d0[todo], d1[todo], g[todo], inv_s[todo] = e0, e1, eg, es
        todo = todo[np.abs(e0 - target[todo]) > tol[todo]]
    return z, d0, d1, _d2(coef, g, inv_s)


def _trapezoid_path(lam, omega, x, c, wc, d2_c, h, v_max, rtol):
    """Trapezoidal sums with steps ``h`` and ``2h`` along the steepest-descent path.

    Also returns the path points and slopes ``s'(v)`` at the nodes ``v = j h``,
    ``j = 0 .. J`` (``(B, J + 1)`` complex), for the refinement.
    """
    b = lam.shape[0]
    coef = _path_coefficients(lam, omega, x, c, wc)
    slope0 = 1j / np.sqrt(d2_c)  # s'(0)
    f0 = 0.5 * np.imag(slope0)
    fine = f0.copy()
    coarse = f0.copy()
    n_nodes = int(math.ceil(v_max / h))
    nodes = np.zeros((b, n_nodes + 1), dtype=complex)
    slopes = np.empty((b, n_nodes + 1), dtype=complex)
    slopes[:, 0] = slope0
    z = np.zeros(b, dtype=complex)
    slope = slope0.copy()
    curv = np.zeros(b, dtype=complex)
    ok = np.ones(b, dtype=bool)
    for j in range(1, n_nodes + 1):
        v = j * h
        target = -0.5 * v * v
        tol = max(1e-13, 0.1 * rtol) * max(1.0, -target)
        z = z + h * slope + 0.5 * h * h * curv  # second-order predictor
        z, d0, d1, d2 = _newton_on_path(coef, z, np.full(b, target), np.full(b, tol), polish=rtol < 1e-8)
        ok &= (np.abs(d0 - target) <= 100.0 * tol) & (z.imag >= 0.0)
        # derivatives of the path z(v), from D(z(v)) = -v^2 / 2
        slope = -v / d1
        curv = -(1.0 + d2 * slope * slope) / d1
        nodes[:, j] = z
        slopes[:, j] = slope
        term = math.exp(target) * np.imag(slope)
        fine += term
        if j % 2 == 0:
            coarse += term
    return h * fine, 2.0 * h * coarse, ok, nodes, slopes


def _midpoints(lam, omega, x, c, wc, nodes, slopes, h, rtol):
    """Path points at the midpoints ``v = (j + 1/2) h`` of the nodes, all at once.

    Start: the cubic Hermite interpolant of the path between the two neighbouring
    nodes (error ``O(h^4)``), then Newton on ``D(z) = -v^2 / 2`` (flattened over rows
    and midpoints). Returns ``(sum_j exp(-v_j^2 / 2) Im s'(v_j), ok, z, s')``.
    """
    b, j1 = nodes.shape
    n_mid = j1 - 1
    v = (np.arange(n_mid) + 0.5) * h
    z0 = 0.5 * (nodes[:, :-1] + nodes[:, 1:]) + 0.125 * h * (slopes[:, :-1] - slopes[:, 1:])
    target = np.broadcast_to(-0.5 * v * v, (b, n_mid)).ravel()
    tol = np.maximum(1e-13, 0.1 * rtol) * np.maximum(1.0, -target)
    rep = np.repeat(np.arange(b), n_mid)
    coef = tuple(q[rep] for q in _path_coefficients(lam, omega, x, c, wc))
    z, d0, d1, _ = _newton_on_path(coef, z0.ravel(), target, tol, polish=rtol < 1e-8)
    ok = ((np.abs(d0 - target) <= 100.0 * tol) & (z.imag >= 0.0)).reshape(b, n_mid).all(axis=1)
    slope = (-np.broadcast_to(v, (b, n_mid)).ravel() / d1).reshape(b, n_mid)
    total = np.imag(slope) @ np.exp(-0.5 * v * v)
    return total, ok, z.reshape(b, n_mid), slope


def log_ball_exceedance(mean, cov, radius, *, rtol: float = DEFAULT_RTOL) -> np.ndarray:
    """``log P(||X|| > r)`` for ``X ~ N(mean, cov)`` (see :func:`log_ball_tails`)."""
    return log_ball_tails(mean, cov, radius, rtol=rtol)[0]


def ball_exceedance(mean, cov, radius, *, rtol: float = DEFAULT_RTOL) -> np.ndarray:
    """``P(||X|| > r)`` for ``X ~ N(mean, cov)``, vectorised, to relative error ``rtol``.

    Args:
        mean: Means ``(..., k)`` (any ``k``; 3 for an end-effector error).
        cov: Covariances ``(..., k, k)``; singular or zero allowed (zero gives the
            indicator of ``||mean|| > r``).
        radius: Radius ``r >= 0`` (e.g. ``e_max`` in [m]), broadcast to the batch.
        rtol: Target relative error (default ``1e-14``).

    Returns:
        Probabilities of the broadcast batch shape (they underflow to 0 below about
        1e-308; use :func:`log_ball_exceedance` there).

    Raises:
        InvalidParameterError: see :func:`log_ball_tails`.
    """
    return np.exp(log_ball_tails(mean, cov, radius, rtol=rtol)[0])


def ball_probability(mean, cov, radius, *, rtol: float = DEFAULT_RTOL) -> np.ndarray:
    """``P(||X|| <= r)`` for ``X ~ N(mean, cov)``, same accuracy (lower tail direct)."""
    return np.exp(log_ball_tails(mean, cov, radius, rtol=rtol)[1])
