"""The exact conditional method: ``p_f`` as an average of Gaussian ball tails.

Derivation (see also ``docs/exact_method.md``)
----------------------------------------------
Split the standard normals ``u`` into the clearance angles' normals ``a`` (one per
clearance joint, ``limit_state.angle_indices``) and the rest ``b`` (the four other
parameters of each joint and the actuator errors). With ``g_j = gamma_j (1 + cov_j
a_j)`` fixed, every screw of paper Eq. 2::

    de_j = [Bxy cos g, Bxy sin g, Bz, bxy cos g, bxy sin g, bz]

is affine in ``(Bz, Bxy, bxy, bz)_j = mean * (1 + cov * b)``, and the measured error
``e = R (M de + A dq)`` (``R`` picks ``dp_t`` or ``dp_r``) is affine in the Gaussian
vector ``b``. So, given ``a``, ``e | a ~ N(mu(a), S(a))`` exactly (no linearisation
beyond the paper's first-order error map), with ``mu`` and ``S`` given by
``limit_state.conditional_gaussian`` (the actuator errors only add ``A A^T sigma_q^2``
to ``S``). The conditional failure probability is the Gaussian mass outside the ball
of radius ``e_max``::

    p(a) = P(||e|| > e_max | a) = P(Q > e_max^2),  Q = sum_i lam_i (z_i + d_i)^2,

a 3-D generalised non-central chi-square tail, computed to a relative error
``rtol`` by :func:`pinclear.reliability.gchisq.log_ball_exceedance`. By the tower
property (Rao-Blackwell)::

    p_f = E_a[ p(a) ],   a ~ N(0, I_n),

an integral over only ``n`` dimensions (3 for the paper's 3R, 6 for UR5) of a smooth,
strictly positive function, so its estimator has a far smaller variance than the
indicator average of plain Monte Carlo, and it never returns 0.

Proposal. For rare events ``p(a)`` concentrates where the angles line up the
clearance errors, so the angles are importance-sampled from the defensive mixture::

    q(a) = alpha_0 phi(a) + sum_k alpha_k N(a; m_k, H_k^-1),

where ``m_k`` are the local maxima of ``log phi(a) + log p(a)`` (damped Newton with
finite-difference derivatives from the 24 best distinct points of a nominal and a
wider pilot, then the symmetry images of the modes found: there are typically several,
related by the symmetries of the arm and the periodicity of ``p`` in the angles),
``H_k`` the negative Hessians there, ``alpha_k`` their Laplace masses and
``alpha_0 = 0.1``. The weight ``phi / q <= 1 / alpha_0`` is bounded, so the estimator
is unbiased with finite variance whatever the modes found. Everything that only
shapes the proposal (the pilots, the mode search, ``importance="auto"``) uses the
saddle-point tail ``p~(a)`` of :mod:`pinclear.reliability.saddlepoint` (about 10x
cheaper than the exact tail); a poor ``q`` costs variance, never accuracy, but a
missed mode is a heavy tail that small samples under-report (the estimate and its
standard error both come out low). So: the exact periodic images (``p`` repeats every
``limit_state.angle_periods`` in each angle) and the mirror images ``u_j -> -u_j`` of
the modes found are added (:func:`_symmetry_images`); if a mixture-pilot point shows
``phi p~ / q`` far above the pilot estimate (a missed mode), the search is rerun from
such points once; and a mixture pilot with a per-sample coefficient of variation above
``WIDEN_CV`` is retried with every component ``WIDEN`` times wider.

Stratified RQMC. Component ``k`` of ``q`` (``k = 0`` the nominal) gets its own block
of ``n`` Sobol' dimensions and ``n_k ~ beta_k N`` points per replicate, and::

    I = sum_k alpha_k mean_{i <= n_k} f(a_ki),   a_ki ~ q_k,   f = phi p / q,

which is unbiased for any ``n_k >= 1`` (``E f(a_ki) = E_{q_k} f``, and
``sum_k alpha_k E_{q_k} f = E_q f = p_f``). Unlike picking the component with one
uniform coordinate, each block's integrand is smooth, so RQMC keeps its advantage.
``beta`` blends Neyman's allocation ``alpha_k sigma_k`` (``sigma_k`` from the mixture
pilot) with the proportional one. ``R`` independent replicates are randomised from
one unscrambled Sobol' sequence by a random linear matrix scramble, a digital shift
and a uniform jitter inside the last cell (every point exactly uniform), and the
standard error is the spread of the ``R`` replicate estimates (honest whatever the
integrand's smoothness; ``sampler="random"`` uses pseudo-random points).

Control variate (``control_variate=True``, the default). Write::

    p_f = E_q[w p~] + E_q[w (p - p~)],   w = phi / q.

The first term is estimated by ``I`` above with ``f = w p~`` on all the points (cheap
saddle-point tails); the second, a correction of relative size ~1e-4 (the
saddle-point error where the mass is), by ``m`` exact tails per replicate at points
picked from that replicate's own points: component ``k`` with probability
``alpha_k``, then one of its ``n_k`` points uniformly at random. Each pick is
distributed as ``q`` (every RQMC point is marginally ``q_k``), so its term is an
unbiased estimate of the correction; the replicate estimate
``A_r + B_r`` is unbiased for ``p_f`` whatever the accuracy of ``p~``, and the
spread of the ``R`` replicates includes both terms' variances and their
covariance. The exact tail enters every estimate. ``m`` (1 at first) and ``N`` grow,
one at a time, for whichever term has the larger variance per unit cost (an exact
tail is taken as 8 saddle-point ones), until the relative standard error reaches
``target_cov``. With ``control_variate=False`` every point gets the exact tail.
"""

from __future__ import annotations

import math
import time
import warnings

import numpy as np
from scipy.special import ndtri
from scipy.stats import norm, qmc

from ...errors import InvalidParameterError, ReliabilityError
from ..gchisq import log_ball_exceedance
from ..mc import resolve_seed
from ..result import Diagnostics, ReliabilityResult
from ..saddlepoint import log_spa_rows

__all__ = ["conditional_exact", "conditional_log_pf", "conditional_log_pf_spa"]

#: Rows per call of the tail routine (memory bound).
CHUNK = 8192
#: Weight of the nominal density in the importance mixture (bounds phi / q by 10).
DEFENSIVE = 0.1
#: Inflation of the Laplace covariances of the mixture components.
INFLATE = 1.0
#: ``importance="auto"`` builds the mixture when the nominal pilot's per-sample
#: coefficient of variation exceeds this, and keeps it when it lowers that by more
#: than ``AUTO_GAIN`` (the nominal Sobol' points gain more from QMC than the mixture).
AUTO_CV = 2.0
AUTO_GAIN = 3.0
#: Control variate: first angle samples per replicate of the saddle-point term and of
#: the exact correction, and the cost of an exact tail relative to a saddle-point one
#: (used, with the measured replicate variances, to decide which term to refine).
CV_FIRST = 64
CV_FIRST_EXACT = 1
CV_COST_RATIO = 8.0
#: Scale of the wide pilot that adds mode-search starts far from the origin.
WIDE = 2.0
#: A mixture-pilot point whose term exceeds the pilot estimate this many times starts
#: a second mode search.
MISSED_RATIO = 8.0
#: A mixture pilot with a per-sample coefficient of variation above ``WIDEN_CV`` is
#: retried with every component ``WIDEN`` times wider (kept if more even).
WIDEN_CV = 1.0
WIDEN = 1.6
#: Share of the proportional allocation in the blend with Neyman's (see _mixture_pilot).
ALLOC_MIX = 0.25
#: With ``n_angles`` fixed, the exact correction uses this fraction of the samples.
CV_EXACT_FRACTION = 1.0 / 16.0
_LOG_2PI = math.log(2.0 * math.pi)


def _check_structure(limit_state) -> int:
    if not hasattr(limit_state, "conditional_gaussian") or not hasattr(limit_state, "e_max"):
        raise ReliabilityError(
            f"method 'exact' needs a limit state with the conditional-Gaussian structure "
            f"(conditional_gaussian(angle_u) and e_max); {type(limit_state).__name__} has none: "
            "use method 'mc', 'is', 'form' or 'sorm' instead")
    if hasattr(limit_state, "angle_indices"):
        return int(np.asarray(limit_state.angle_indices).size)
    return int(limit_state.clearances.n_joints)


def conditional_log_pf(limit_state, angle_u: np.ndarray, *, rtol: float = 1e-6) -> np.ndarray:
    """``log P(e_T > e_max | angles)`` for angle standard normals ``angle_u (N, n)``.

    Chunked over rows; exact up to ``rtol`` (relative, see
    :func:`pinclear.reliability.gchisq.log_ball_exceedance`).
    """
    a = np.atleast_2d(np.asarray(angle_u, dtype=float))
    out = np.empty(a.shape[0])
    for start in range(0, a.shape[0], CHUNK):
        mean, cov = limit_state.conditional_gaussian(a[start : start + CHUNK])
        out[start : start + CHUNK] = log_ball_exceedance(mean, cov, limit_state.e_max, rtol=rtol)
    return out


def conditional_log_pf_spa(limit_state, angle_u: np.ndarray) -> np.ndarray:
    """Saddle-point approximation of :func:`conditional_log_pf` (about 10x cheaper).

    See :func:`pinclear.reliability.saddlepoint.log_ball_exceedance_spa`.
    """
    a = np.atleast_2d(np.asarray(angle_u, dtype=float))
    out = np.empty(a.shape[0])
    e_max = float(limit_state.e_max)
    if not (math.isfinite(e_max) and e_max > 0.0 and np.all(np.isfinite(a))):
        raise InvalidParameterError(f"need finite angles and e_max > 0; got e_max={e_max!r}")
    for start in range(0, a.shape[0], CHUNK):
        mean, cov = limit_state.conditional_gaussian(a[start : start + CHUNK])
        out[start : start + CHUNK] = log_spa_rows(mean, cov, np.full(mean.shape[0], e_max))
    return out


def _log_phi(a: np.ndarray) -> np.ndarray:
    return -0.5 * np.einsum("ij,ij->i", a, a) - 0.5 * a.shape[1] * _LOG_2PI


# -- importance mixture ------------------------------------------------------------
class _Mixture:
    """Defensive Gaussian mixture on angle space, sampled from uniforms."""

    def __init__(self, means, covs, weights):
        self.means = np.asarray(means, float)  # (K, n)
        self.chols = np.linalg.cholesky(np.asarray(covs, float))  # (K, n, n)
        w = np.asarray(weights, float)
        self.weights = w / w.sum()  # includes the nominal component first
        inv = np.linalg.inv(self.chols)
        self.inv_chols = inv
        # log_density: y_k = inv_k (a - m_k) for all k by one product
        self._inv_stack = inv.reshape(-1, inv.shape[-1]).T  # (n, K n)
        self._inv_means = np.einsum("kij,kj->ki", inv, self.means).ravel()
        self.log_dets = 2.0 * np.sum(np.log(np.diagonal(self.chols, axis1=1, axis2=2)), axis=1)

    def widened(self, factor: float) -> _Mixture:
        """The same mixture with every component's standard deviations times ``factor``."""
        covs = self.chols @ np.swapaxes(self.chols, -1, -2) * factor**2
        return _Mixture(self.means, covs, self.weights)

    @property
    def n_components(self) -> int:
        return self.weights.size

    def component_points(self, k: int, z: np.ndarray) -> np.ndarray:
        """Points of component ``k`` (0 is the nominal) from standard normals ``z``."""
        if k == 0:
            return z
        return self.means[k - 1] + z @ self.chols[k - 1].T

    def log_density(self, a: np.ndarray) -> np.ndarray:
        """``log q(a)`` for points ``a (N, n)``, all components in one batch."""
        n = a.shape[1]
        y = a @ self._inv_stack - self._inv_means  # (N, (K - 1) n)
        terms = np.empty((a.shape[0], self.n_components))
        terms[:, 0] = math.log(self.weights[0]) + _log_phi(a)
        terms[:, 1:] = (np.log(self.weights[1:]) - 0.5 * (n * _LOG_2PI + self.log_dets)
                        - 0.5 * (y * y).reshape(a.shape[0], -1, n).sum(axis=2))
        top = terms.max(axis=1)
        return top + np.log(np.exp(terms - top[:, None]).sum(axis=1))


def _distinct(points, values, radius=0.25):
    """Indices of the points kept greedily by value: the best, then the best farther
    than ``radius`` from every kept one."""
    order = np.argsort(-values)
    close = np.sum((points[order, None, :] - points[None, order, :]) ** 2, axis=-1) < radius**2
    taken = np.zeros(order.size, dtype=bool)
    for i in range(order.size):
        taken[i] = not np.any(close[i] & taken)
    return order[taken]


def _symmetry_images(log_p, modes, hvals, neg_h, periods, counter):
    """The distinct modes and the modes of ``h`` their symmetries predict.

    *Periodic images* (exact): ``p`` repeats every ``P_j`` in each angle
    (``periods``, ``inf`` or ``None``: none) and ``log phi`` has the constant Hessian
    ``-I``, so around the image ``a = m + k P_j e_j`` of a mode ``m``, ``h`` has the
    Hessian ``-H`` of ``m`` and the gradient ``m - a``: its maximum is near
    ``a + H^-1 (m - a)``, with the value ``h(m) + log phi(a) - log phi(m) + (m - a)^T
    H^-1 (m - a) / 2``. Kept for ``k = +-1`` where that step is below 1.5 and that
    value above the floor.
    *Mirror images* (approximate: the arm's near-symmetries): ``u_j -> -u_j`` of each
    mode, with the mirrored Hessian.
    The modes considered are those within ``log(1e3) + 1`` of the best (the floor);
    ``h`` is evaluated at all candidates in one batch, and those above the floor and
    farther than 1 from every mode (not a point on a known mode's flank: the mirror of
    a mode near ``u_j = 0``) are added.
    """
    floor = float(np.max(hvals)) - math.log(1e3) - 1.0
    idx = np.flatnonzero(hvals > floor)
    m, nh = modes[idx], neg_h[idx]  # (M, n), (M, n, n)
    n = modes.shape[1]
    mirror = 1.0 - 2.0 * np.eye(n)  # row j flips u_j
    cand = [(m[:, None, :] * mirror[None]).reshape(-1, n)]
    cand_h = [(nh[:, None] * mirror[None, :, :, None] * mirror[None, :, None, :])
              .reshape(-1, n, n)]
    dirs = np.array([], dtype=int) if periods is None else np.flatnonzero(np.isfinite(periods))
    if dirs.size:
        w, v = np.linalg.eigh(0.5 * (nh + np.swapaxes(nh, -1, -2)))
        inv = (v / np.clip(w, 0.25, None)[:, None, :]) @ np.swapaxes(v, -1, -2)  # H^-1
        per = periods[dirs]  # (J,)
        sign = np.array([1.0, -1.0])
        # image a = m + k P_j e_j, gradient m - a = -k P_j e_j, step H^-1 (m - a)
        step = -(sign[None, None, :, None] * per[None, :, None, None]
                 * np.swapaxes(inv[:, :, dirs], 1, 2)[:, :, None, :])  # (M, J, 2, n)
        h_a = (hvals[idx][:, None, None]
               - 0.5 * (2.0 * sign[None, None, :] * per[None, :, None] * m[:, dirs][:, :, None]
                        + per[None, :, None] ** 2)
               + 0.5 * per[None, :, None] ** 2 * inv[:, dirs, dirs][:, :, None])
        ok = (np.linalg.norm(step, axis=-1) < 1.5) & (h_a > floor)
        shift = np.zeros(step.shape)
        shift[:, np.arange(dirs.size), :, dirs] = sign[None, None, :] * per[:, None, None]
        cand.append((m[:, None, None, :] + shift + step)[ok])
        cand_h.append(nh[np.broadcast_to(np.arange(idx.size)[:, None, None], ok.shape)[ok]])
    cand, cand_h = np.concatenate(cand), np.concatenate(cand_h)
    new = np.min(np.sum((cand[:, None, :] - modes[None]) ** 2, axis=-1), axis=1) > 1.0
    cand, cand_h = cand[new], cand_h[new]
    if cand.shape[0] == 0:
        return modes, hvals, neg_h
    h_c = log_p(cand) + _log_phi(cand)
    counter[0] += cand.shape[0]
    keep = h_c > floor
    return (np.concatenate([modes, cand[keep]]), np.concatenate([hvals, h_c[keep]]),
            np.concatenate([neg_h, cand_h[keep]]))


def _fd_newton(log_p, starts, counter, iters=3, step=5e-2):
    """Local maxima of ``h(a) = log phi(a) + log_p(a)`` from ``starts (M, n)``.

    ``log_p`` is the (saddle-point) conditional log tail. Damped Newton with central
    finite-difference gradients and Hessians, all starts evaluated in one batch per
    iteration. Returns ``(modes, h, neg_hessians)``.
    """
    a = np.array(starts, dtype=float)
    m, n = a.shape
    eye = np.eye(n) * step
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]

    def stencil(x):
        pts = [x]
        for i in range(n):
            pts += [x + eye[i], x - eye[i]]
        for i, j in pairs:
            pts += [x + eye[i] + eye[j], x - eye[i] - eye[j], x + eye[i] - eye[j],
                    x - eye[i] + eye[j]]
        pts = np.stack(pts, axis=1).reshape(-1, n)
        vals = log_p(pts) + _log_phi(pts)
        counter[0] += pts.shape[0]
        vals = np.maximum(vals.reshape(x.shape[0], -1), -1e300)  # log p = -inf: keep finite
        h0 = vals[:, 0]
        grad = np.empty((x.shape[0], n))
        hess = np.empty((x.shape[0], n, n))
        for i in range(n):
            fp, fm = vals[:, 1 + 2 * i], vals[:, 2 + 2 * i]
            grad[:, i] = (fp - fm) / (2 * step)
            hess[:, i, i] = (fp - 2 * h0 + fm) / step**2
        base = 1 + 2 * n
        for p, (i, j) in enumerate(pairs):
            f = vals[:, base + 4 * p : base + 4 * p + 4]
            hij = (f[:, 0] + f[:, 1] - f[:, 2] - f[:, 3]) / (4 * step**2)
            hess[:, i, j] = hess[:, j, i] = hij
        return h0, grad, hess

    h0, grad, hess = stencil(a)
    active = np.ones(m, dtype=bool)
    for _ in range(iters):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        # Newton on -h with a Levenberg shift that makes the model convex
        neg = -hess[idx]
        lam_min = np.linalg.eigvalsh(neg)[:, 0]
        shift = np.where(lam_min < 0.1, 0.1 - lam_min, 0.0)
        delta = np.linalg.solve(neg + shift[:, None, None] * np.eye(n),
                                grad[idx][..., None])[..., 0]
        norms = np.linalg.norm(delta, axis=1)
        delta *= np.minimum(1.0, 1.5 / np.maximum(norms, 1e-300))[:, None]
        h_t, g_t, hs_t = stencil(a[idx] + delta)
        better = h_t >= h0[idx] - 1e-12
        a[idx] = np.where(better[:, None], a[idx] + delta, a[idx])
        h0[idx] = np.where(better, h_t, h0[idx])
        grad[idx] = np.where(better[:, None], g_t, grad[idx])
        hess[idx] = np.where(better[:, None, None], hs_t, hess[idx])
        # converged starts, and starts that joined a better one, stop iterating
        done = (np.linalg.norm(grad[idx], axis=1) < 1e-3) | (norms < 1e-4)
        close = np.sum((a[idx, None, :] - a[None, :, :]) ** 2, axis=-1) < 0.01
        ahead = (h0[None, :] > h0[idx, None]) | ((h0[None, :] == h0[idx, None])
                                                 & (np.arange(m)[None, :] < idx[:, None]))
        active[idx[done | np.any(close & ahead, axis=1)]] = False
    return a, h0, -hess


def _build_mixture(log_p, pilot_a, pilot_h, counter, n_starts=24, found=None, periods=None):
    """Modes of ``h`` from the best distinct pilot points, and the defensive mixture.

    ``found``: modes of an earlier round ``(modes, h, neg_hessians)``, merged in.
    ``periods``: period of ``p`` in each angle coordinate (``inf`` or ``None``: none),
    for the modes' symmetry images (:func:`_symmetry_images`).
    Returns ``(mixture, info, found)`` with the distinct modes found so far.
    """
    top = pilot_a[np.argsort(-pilot_h)]
    alive = np.ones(top.shape[0], dtype=bool)
    starts = []
    while np.any(alive) and len(starts) < n_starts:  # greedy: best, then best far from it
        i = int(np.argmax(alive))
        starts.append(top[i])
        alive &= np.sum((top - top[i]) ** 2, axis=1) > 1.0
    starts = np.array(starts)
    modes, hvals, neg_h = _fd_newton(log_p, starts, counter)
    if found is not None:
        modes, hvals, neg_h = (np.concatenate([f, x]) for f, x in
                               zip(found, (modes, hvals, neg_h), strict=True))
    kept = _distinct(modes, hvals)
    modes, hvals, neg_h = modes[kept], hvals[kept], neg_h[kept]
    # the symmetry images of the distinct modes (periodic ones and mirrors)
    modes, hvals, neg_h = _symmetry_images(log_p, modes, hvals, neg_h, periods, counter)
    # Laplace masses; covariances (inflated, positive definite)
    n = modes.shape[1]
    kept = _distinct(modes, hvals)
    w, v = np.linalg.eigh(0.5 * (neg_h[kept] + np.swapaxes(neg_h[kept], -1, -2)))
    w = np.clip(w, 0.25, None)  # curvature floor: variance at most 4 per direction
    covs = (v / w[:, None, :]) @ np.swapaxes(v, -1, -2) * INFLATE**2
    logmass = hvals[kept] + 0.5 * (n * _LOG_2PI - np.sum(np.log(w), axis=1))
    sel = logmass >= logmass.max() - math.log(1e3)
    kept, covs, logmass = kept[sel], covs[sel], logmass[sel]
    mass = np.exp(logmass - logmass.max())
    comp_w = (1.0 - DEFENSIVE) * mass / mass.sum()
    mixture = _Mixture(modes[kept], covs, np.concatenate([[DEFENSIVE], comp_w]))
    info = {"modes": modes[kept], "log_h_at_modes": hvals[kept],
            "component_weights": mixture.weights}
    return mixture, info, (modes, hvals, neg_h)


def _mixture_pilot(mixture, log_p, n_mix, gen, counter):
    """Stratified pseudo-random pilot of the mixture: allocation and per-sample CV.

    Also returns the pilot points and ``log(phi p / q / p_hat)`` at them (large where
    the mixture misses mass).

    Component ``k`` (weight ``alpha_k``) gets about ``alpha_k n_mix`` points; the
    spread ``sigma_k`` of ``phi p / q`` in each gives the allocation
    ``beta_k ~ (1 - ALLOC_MIX) alpha_k sigma_k / sum(alpha sigma) + ALLOC_MIX alpha_k``
    (Neyman's, blended with the proportional one against a noisy ``sigma_k``) and the
    per-sample coefficient of variation of sampling from ``q`` itself (for the
    ``importance="auto"`` decision).
    """
    alphas = mixture.weights
    sizes = [max(4, int(round(alpha * n_mix))) for alpha in alphas]
    dim = mixture.means.shape[1]
    pts = [mixture.component_points(k, gen.standard_normal((m, dim)))
           for k, m in enumerate(sizes)]
    a = np.concatenate(pts)
    log_t = _log_phi(a) - mixture.log_density(a) + log_p(a)
    counter[0] += a.shape[0]
    t = np.exp(log_t - log_t.max())
    means, sq, sig = [], [], []
    start = 0
    for m in sizes:
        tk = t[start : start + m]
        start += m
        means.append(tk.mean())
        sq.append(np.mean(tk * tk))
        sig.append(tk.std(ddof=1))
    p_hat = float(np.dot(alphas, means))
    second = float(np.dot(alphas, sq))
    cv = math.sqrt(max(second - p_hat * p_hat, 0.0)) / p_hat if p_hat > 0 else float("inf")
    log_p_hat = math.log(p_hat) + float(log_t.max()) if p_hat > 0 else -math.inf
    ney = alphas * np.array(sig)
    if not np.all(np.isfinite(ney)) or ney.sum() <= 0.0:
        return alphas, cv, a, log_t - log_p_hat
    beta = (1.0 - ALLOC_MIX) * ney / ney.sum() + ALLOC_MIX * alphas
    return beta / beta.sum(), cv, a, log_t - log_p_hat


# -- sampling --------------------------------------------------------------------------
_BITS = 30


class _Uniforms:
    """Uniforms ``(R, m, d)`` for ``R`` independent replicates, row ranges on demand.

    ``sampler="sobol"``: one unscrambled Sobol' base sequence (scipy), randomised
    independently for every replicate by a random linear matrix scramble and a
    digital shift (the randomisation of ``scipy.stats.qmc.Sobol(scramble=True)``,
    vectorised here so that ``R`` replicates cost one engine) and a uniform jitter
    inside the last binary cell, so that every point is exactly uniform. Rows
    ``lo:hi`` of a dimension block always return the same replicate points.
    ``sampler="random"``: pseudo-random uniforms.
    """

    def __init__(self, dim, n_rep, sampler, gen, max_rows=2**20):
        self.sampler = sampler
        self.gen = gen
        self.n_rep = n_rep
        self.base_dim = dim
        if sampler == "sobol":
            self.engine = qmc.Sobol(dim, scramble=False, bits=_BITS)
            self.base = np.empty((0, dim), dtype=np.int64)
            # only the leading digits that the sequence can resolve are scrambled
            self.bits = min(_BITS, max(20, int(max_rows).bit_length() + 1))
            bit = np.int64(1) << np.arange(self.bits, dtype=np.int64)
            low = gen.integers(0, 2**self.bits, size=(n_rep, dim, self.bits), dtype=np.int64)
            masks = bit | (low & (bit - 1))  # input bit b -> bit b and random lower bits
            self.shift = gen.integers(0, 2**self.bits, size=(n_rep, dim), dtype=np.int64)
            # the GF(2) matrix product as byte lookup tables: table[k][r, d, v] is the XOR of
            # the masks of the set bits of byte value v at byte position k
            self.tables = []
            for k in range(0, self.bits, 8):
                t = np.zeros((n_rep, dim, 256), dtype=np.int64)
                for j in range(min(8, self.bits - k)):
                    t[:, :, 1 << j : 2 << j] = t[:, :, : 1 << j] ^ masks[:, :, k + j, None]
                self.tables.append(t.ravel())  # flat: one np.take per byte position
            # offset of table (r, d) in the flat tables
            self.offsets = (np.arange(n_rep * dim, dtype=np.int64) * 256).reshape(n_rep, 1, dim)

    def rows(self, lo: int, hi: int) -> np.ndarray:
        """Rows ``lo:hi`` of every replicate's sequence, ``(R, hi - lo, dim)``."""
        if self.sampler != "sobol":
            return self.gen.random((self.n_rep, hi - lo, self.base_dim))
        if hi > self.base.shape[0]:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # balance warning
                new = self.engine.random(hi - self.base.shape[0])
            ints = np.rint(new * 2.0**_BITS).astype(np.int64) >> (_BITS - self.bits)
            self.base = np.concatenate([self.base, ints])
        x = self.base[lo:hi]
        y = np.broadcast_to(self.shift[:, None, :], (self.n_rep,) + x.shape).copy()
        for k, table in enumerate(self.tables):
            y ^= table.take(self.offsets + ((x >> (8 * k)) & 255)[None])
        return (y + self.gen.random(y.shape)) * 2.0**-self.bits


class _Strata:
    """Angle samples of the main estimate, by replicate and mixture component.

    Flat storage (memory proportional to the points): the points are appended in
    batches; in a batch, component ``k`` contributes ``d_k`` points per replicate,
    replicate-major. ``counts[k]`` is the number of points of component ``k`` in
    each replicate, ``group = r * K + k`` labels every point.
    """

    def __init__(self, n_rep: int, n_comp: int, dim: int):
        self.n_rep, self.n_comp = n_rep, n_comp
        self.counts = np.zeros(n_comp, dtype=np.int64)
        self.a = np.empty((0, dim))
        self.log_w = np.empty(0)  # log(phi / q)
        self.log_tail = np.empty(0)  # log conditional tails (saddle-point or exact)
        self.group = np.empty(0, dtype=np.int64)
        self._first = np.empty((0, n_comp), dtype=np.int64)  # per batch: first rank of k
        self._size = np.empty((0, n_comp), dtype=np.int64)  # per batch: d_k
        self._offset = np.empty((0, n_comp), dtype=np.int64)  # flat start of k's points

    def add(self, comps, adds, a, log_w, log_tail) -> None:
        """Append a batch: ``adds[j]`` points per replicate of component ``comps[j]``."""
        first = self.counts.copy()
        size = np.zeros(self.n_comp, dtype=np.int64)
        offset = np.zeros(self.n_comp, dtype=np.int64)
        start = self.log_w.size
        groups = []
        rep = np.arange(self.n_rep, dtype=np.int64)
        for k, d in zip(comps, adds, strict=True):
            size[k], offset[k] = d, start
            start += self.n_rep * d
            groups.append(np.repeat(rep * self.n_comp + k, d))
        self.counts += size
        self.a = np.concatenate([self.a, a])
        self.log_w = np.concatenate([self.log_w, log_w])
        self.log_tail = np.concatenate([self.log_tail, log_tail])
        self.group = np.concatenate([self.group, *groups])
        self._first = np.vstack([self._first, first])
        self._size = np.vstack([self._size, size])
        self._offset = np.vstack([self._offset, offset])

    def positions(self, r, k, i) -> np.ndarray:
        """Flat positions of the ``i``-th point of component ``k`` in replicate ``r``."""
        first = self._first[:, k]  # (n_batches, ...)
        inside = (first <= i) & (i < first + self._size[:, k])
        b = np.argmax(inside, axis=0)
        return self._offset[b, k] + r * self._size[b, k] + (i - self._first[b, k])

    def means(self, t: np.ndarray) -> np.ndarray:
        """Per replicate and component means of the values ``t`` of the points, ``(R, K)``."""
        sums = np.bincount(self.group, t, minlength=self.n_rep * self.n_comp)
        return sums.reshape(self.n_rep, self.n_comp) / self.counts

    def pooled_variances(self, t: np.ndarray) -> np.ndarray:
        """Per component sample variance of ``t`` over all replicates, ``(K,)``."""
        comp = self.group % self.n_comp
        n_k = self.counts * self.n_rep
        mean = np.bincount(comp, t, minlength=self.n_comp) / n_k
        dev = t - mean[comp]
        return np.bincount(comp, dev * dev, minlength=self.n_comp) / np.maximum(n_k - 1, 1)


def _grow(m: int) -> int:
    """Next sample size: 64, 96, 128, 192, 256, ... (factor 1.5 or 4/3)."""
    return m * 3 // 2 if m & (m - 1) == 0 else m * 4 // 3


def _check_options(target_cov, n_angles, max_angles, importance, sampler, n_replicates, rtol):
    if n_angles is not None:
        if isinstance(n_angles, bool) or not isinstance(n_angles, (int, np.integer)) or n_angles < 2:
            raise InvalidParameterError(f"n_angles={n_angles!r} must be an integer >= 2")
    elif target_cov is None or not (isinstance(target_cov, (int, float)) and math.isfinite(target_cov)
                                    and 0.0 < target_cov < 1.0):
        raise InvalidParameterError(f"target_cov={target_cov!r} must be in (0, 1)")
    if isinstance(max_angles, bool) or not isinstance(max_angles, (int, np.integer)) or max_angles < 16:
        raise InvalidParameterError(f"max_angles={max_angles!r} must be an integer >= 16")
    if importance not in ("auto", "on", "off", True, False):
        raise InvalidParameterError(
            f"importance={importance!r} is not valid; valid: 'auto', 'on', 'off'")
    if sampler not in ("sobol", "random"):
        raise InvalidParameterError(f"sampler={sampler!r} is not valid; valid: 'sobol', 'random'")
    if isinstance(n_replicates, bool) or not isinstance(n_replicates, (int, np.integer)) \
            or n_replicates < 2:
        raise InvalidParameterError(f"n_replicates={n_replicates!r} must be an integer >= 2")
    if not (isinstance(rtol, (int, float)) and 1e-15 <= rtol <= 1e-2):
        raise InvalidParameterError(f"rtol={rtol!r} must be in [1e-15, 1e-2]")
    return {True: "on", False: "off"}.get(importance, importance)


def conditional_exact(
    limit_state,
    *,
    target_cov: float | None = 0.01,
    n_angles: int | None = None,
    max_angles: int = 1_048_576,
    seed: int | None = 0,
    rng: np.random.Generator | None = None,
    importance: str = "auto",
    sampler: str = "sobol",
    n_replicates: int = 32,
    n_pilot: int = 512,
    rtol: float = 1e-4,
    clearance=None,
    control_variate: bool = True,
) -> ReliabilityResult:
    """``p_f`` at one pose by averaging the exact conditional tail over the angles.

    See the module docstring for the derivation. Works for any number of clearance
    joints, with actuator errors, and for either ``component``.

    Args:
        limit_state: A limit state with ``conditional_gaussian(angle_u)`` and
            ``e_max`` (e.g. :class:`pinclear.limit_state.ClearanceLimitState`).
        target_cov: Sample until the relative standard error of ``p_f`` is at most
            this (checked after each doubling), up to ``max_angles``.
        n_angles: Instead, use this many angle samples (rounded up to a multiple
            of ``n_replicates``); overrides ``target_cov``. With the control variate,
            1/16 of them (at least 2 per replicate) also get the exact tail.
        max_angles: Cap on angle samples (pilots excluded).
        seed: Seed of the generator (ignored when ``rng`` is given).
        rng: Explicit generator.
        importance: ``"auto"`` (importance sampling when it lowers the variance),
            ``"on"`` or ``"off"``.
        sampler: ``"sobol"`` (randomised QMC, ``n_replicates`` scrambles) or
            ``"random"`` (plain Monte Carlo over the angles).
        n_replicates: Independent scrambles (standard error from their spread). 32:
            with 16, the stopping rule (stop once the estimated error is below the
            target) picked low estimates often enough that the errors on UR5 were up
            to 1.5x the reported ones; with 32 their ratio stays within 0.9-1.1.
        n_pilot: Angle samples of the nominal pilot (saddle-point tails); the wide
            pilot and the mixture pilot use ``n_pilot // 2`` each.
        rtol: Relative accuracy of each exact conditional tail (default 1e-4: a bias
            100x below a 1% statistical error; the tails reach 1e-14 when asked).
        clearance: The clearance spec, recorded in the result.
        control_variate: Use the saddle-point tail as a control variate (the
            default): its average over all angle samples plus the exact correction
            ``p - SPA`` averaged over a subset, both unbiased. ``False`` evaluates
            the exact tail at every angle sample.

    Returns:
        A :class:`ReliabilityResult` with ``method="exact"``; ``n_samples`` counts the
        angle samples of the final estimate, ``n_evaluations`` every conditional
        tail evaluated, exact or saddle-point (pilots and mode search included;
        ``diagnostics.details`` has the split ``n_exact_tails``, ``n_spa_tails``).

    Raises:
        ReliabilityError: the limit state has no conditional-Gaussian structure.
        InvalidParameterError: an option out of range.
    """
    n = _check_structure(limit_state)
    importance = _check_options(target_cov, n_angles, max_angles, importance, sampler,
                                n_replicates, rtol)
    if isinstance(n_pilot, bool) or not isinstance(n_pilot, (int, np.integer)) or n_pilot < 16:
        raise InvalidParameterError(f"n_pilot={n_pilot!r} must be an integer >= 16")
    if control_variate not in (True, False):
        raise InvalidParameterError(f"control_variate={control_variate!r} must be True or False")
    gen, seed_used = resolve_seed(seed, rng)
    start_time = time.perf_counter()
    n_spa = [0]
    n_exact = 0
    warn: list[str] = []

    def log_spa(a):
        return conditional_log_pf_spa(limit_state, a)

    # nominal pilot (pseudo-random points, saddle-point tails: only used to decide
    # and to start the mode search)
    pilot_a = gen.standard_normal((n_pilot, n))
    pilot_log_p = log_spa(pilot_a)
    n_spa[0] += n_pilot
    shift = pilot_log_p.max()
    pp = np.exp(pilot_log_p - shift)
    cv_nominal = float(np.std(pp) / np.mean(pp))
    mixture = None
    proposal = "nominal"
    mix_info: dict = {}
    cv_mixture = None
    if importance == "on" or (importance == "auto" and cv_nominal > AUTO_CV):
        # mode-search starts: the nominal pilot and a wider one (WIDE x the standard
        # deviation), which reaches the small, distant modes that the nominal misses
        wide_a = WIDE * gen.standard_normal((max(16, n_pilot // 2), n))
        wide_h = log_spa(wide_a) + _log_phi(wide_a)
        n_spa[0] += wide_a.shape[0]
        try:
            mixture, mix_info, found = _build_mixture(
                log_spa, np.concatenate([pilot_a, wide_a]),
                np.concatenate([pilot_log_p + _log_phi(pilot_a), wide_h]), n_spa,
                periods=getattr(limit_state, "angle_periods", None))
        except np.linalg.LinAlgError as exc:  # pragma: no cover - defensive
            warn.append(f"importance mixture could not be built ({exc}); sampled nominally")
            mixture = None
        if mixture is not None:
            # mixture pilot, stratified like the final estimate: per-component
            # spreads give the auto decision and the allocation of the samples
            n_mix = max(16, n_pilot // 2)
            alloc, cv_mixture, mix_a, log_ratio = _mixture_pilot(mixture, log_spa, n_mix, gen,
                                                                 n_spa)
            # pilot points far above the estimate sit where the mixture misses mass
            # (a mode the search did not reach): search again from them, once
            far = np.min(np.sum((mix_a[:, None, :] - found[0][None]) ** 2, axis=-1), axis=1)
            missed = (log_ratio > math.log(MISSED_RATIO)) & (far > 0.25)
            if np.any(missed):
                try:
                    mixture, mix_info, found = _build_mixture(
                        log_spa, mix_a[missed], log_ratio[missed], n_spa, n_starts=6,
                        found=found, periods=getattr(limit_state, "angle_periods", None))
                    alloc, cv_mixture, _, _ = _mixture_pilot(mixture, log_spa, n_mix, gen,
                                                             n_spa)
                    mix_info["second_search"] = True
                except np.linalg.LinAlgError:  # pragma: no cover - defensive
                    pass
            if cv_mixture > WIDEN_CV:
                # a pilot this uneven: the Laplace components are narrower than phi p
                # (a curved ridge, say); try them wider and keep the more even one
                wider = mixture.widened(WIDEN)
                alloc_w, cv_w, _, _ = _mixture_pilot(wider, log_spa, n_mix, gen, n_spa)
                if cv_w < cv_mixture:
                    mixture, alloc, cv_mixture = wider, alloc_w, cv_w
                    mix_info["widened"] = WIDEN
            if importance == "auto" and AUTO_GAIN * cv_mixture >= cv_nominal:
                mixture = None
            else:
                proposal = "mixture"

    # main estimate: R replicates, each stratified over the mixture components
    # (component k gets n_k ~ beta_k N points of its own Sobol' block, weight
    # alpha_k / n_k), refined by growing N until the target is met
    R = n_replicates
    alphas = np.array([1.0]) if mixture is None else mixture.weights
    alloc = alphas if mixture is None else alloc
    n_comp = alphas.size
    uniforms = _Uniforms(n * n_comp, R, sampler, np.random.default_rng(gen.integers(2**63)),
                         max_rows=max(n_angles or 0, max_angles) // R + 1)
    store = _Strata(R, n_comp, n)

    def counts(total):
        return [max(1, int(round(beta * total))) for beta in alloc]

    # control variate: the exact correction at n_e points per replicate picked from
    # that replicate's points, component k with probability alpha_k and then a
    # uniformly random one of its points (so each pick is distributed as q)
    pick_pos = np.empty((R, 0), dtype=np.int64)  # flat positions in the store
    pick_ex = np.empty((R, 0))
    pick_gen = np.random.default_rng(gen.integers(2**63))
    cum_alpha = np.cumsum(alphas)[:-1]

    def extend(n_c, n_e):
        """Grow to ``n_c`` points per replicate and ``n_e`` exact corrections (or all)."""
        nonlocal n_exact, pick_pos, pick_ex
        targets = counts(n_c)
        haves = store.counts.tolist()
        grow = [k for k in range(n_comp) if targets[k] > haves[k]]
        if grow:
            lo = min(haves[k] for k in grow)
            block = uniforms.rows(lo, max(targets[k] for k in grow))
            adds = [targets[k] - haves[k] for k in grow]
            uni = np.concatenate([block[:, haves[k] - lo : targets[k] - lo, k * n : (k + 1) * n]
                                  .reshape(-1, n) for k in grow])
            a = ndtri(np.clip(uni, 1e-16, 1.0 - 1e-16))
            if mixture is None:
                log_w = np.zeros(a.shape[0])
            else:
                start = 0
                for k, d in zip(grow, adds, strict=True):
                    if k:
                        a[start : start + R * d] = mixture.component_points(k, a[start : start + R * d])
                    start += R * d
                log_w = _log_phi(a) - mixture.log_density(a)
            if control_variate:
                tails = log_spa(a)
                n_spa[0] += tails.size
            else:
                tails = conditional_log_pf(limit_state, a, rtol=rtol)
                n_exact += tails.size
            store.add(grow, adds, a, log_w, tails)
        if control_variate and n_e > pick_pos.shape[1]:
            more = n_e - pick_pos.shape[1]
            ks = np.searchsorted(cum_alpha, pick_gen.random((R, more)), side="right")
            idx = np.floor(pick_gen.random((R, more)) * store.counts[ks]).astype(np.int64)
            pos = store.positions(np.arange(R)[:, None], ks, idx)
            ex = conditional_log_pf(limit_state, store.a[pos.ravel()], rtol=rtol).reshape(R, more)
            n_exact += ex.size
            pick_pos = np.concatenate([pick_pos, pos], axis=1)
            pick_ex = np.concatenate([pick_ex, ex], axis=1)

    def combine():
        """Estimate, standard error and the two terms' means and variances."""
        log_t = store.log_w + store.log_tail
        shift = float(log_t.max())
        if control_variate:
            log_exact = store.log_w[pick_pos] + pick_ex
            shift = max(shift, float(np.max(log_exact)))
        if not math.isfinite(shift):
            shift = 0.0
        t = np.exp(log_t - shift)
        a_rep = store.means(t) @ alphas  # (R,)
        if control_variate:
            tb = np.exp(log_exact - shift) - np.exp(log_t[pick_pos] - shift)
            b_rep = tb.mean(axis=1)
        else:
            b_rep = np.zeros(R)
        est = a_rep + b_rep
        p_s = float(est.mean())
        var_a = float(a_rep.var(ddof=1)) / R
        var_b = float(b_rep.var(ddof=1)) / R
        if sampler == "random" and not control_variate:  # pooled i.i.d. samples
            se_s = math.sqrt(float(np.dot(alphas**2, store.pooled_variances(t) / (R * store.counts))))
        else:  # spread of the independent replicates
            se_s = float(est.std(ddof=1) / math.sqrt(R))
        scale = math.exp(shift)
        stats = {"a": float(a_rep.mean()) * scale, "b": float(b_rep.mean()) * scale,
                 "var_a": var_a * scale**2, "var_b": var_b * scale**2}
        return p_s * scale, se_s * scale, stats

    if n_angles is not None:
        n_c = int(math.ceil(n_angles / R))
        n_e = max(2, int(math.ceil(n_c * CV_EXACT_FRACTION))) if control_variate else n_c
        extend(n_c, min(n_e, n_c))
        p_f, se, cv_stats = combine()
        reached = True
    else:
        n_c = CV_FIRST
        n_e = min(CV_FIRST_EXACT, n_c) if control_variate else n_c
        reached = False
        while True:
            extend(n_c, n_e)
            p_f, se, cv_stats = combine()
            if p_f > 0.0 and se <= target_cov * p_f:
                reached = True
                break
            grown = _grow(n_c)
            can_c = grown * R <= max_angles
            if not control_variate:
                if not can_c:
                    break
                n_c = n_e = grown
                continue
            # refine the term with the larger variance per unit cost
            gain_a = cv_stats["var_a"] / n_c
            gain_b = cv_stats["var_b"] / (n_e * CV_COST_RATIO)
            if n_e < n_c and (gain_b > gain_a or not can_c):
                n_e *= 2
            elif can_c:
                n_c = grown
            else:
                break
    n_used = store.log_w.size
    if not reached:
        warn.append(f"target relative standard error {target_cov} not reached with "
                    f"{n_used} angle samples (got {se / p_f if p_f > 0 else float('inf'):.3g}); "
                    "raise max_angles")

    allw = store.log_w
    allt = allw + store.log_tail
    ew = np.exp(allw - allw.max())
    ess_weights = float(ew.sum() ** 2 / np.sum(ew * ew))
    et = np.exp(allt - allt.max())
    ess_terms = float(et.sum() ** 2 / np.sum(et * et))
    if ess_terms < 50:
        warn.append(f"effective sample size of the estimator is only {ess_terms:.0f}: a few "
                    "angle samples dominate; the standard error may be unreliable")
    if mixture is not None and ess_weights < 0.05 * n_used:
        warn.append(f"importance weights are uneven (ESS {ess_weights:.0f} of {n_used})")
    seconds = time.perf_counter() - start_time
    ci = (max(0.0, p_f - 1.959963984540054 * se), min(1.0, p_f + 1.959963984540054 * se))
    details = {
        "proposal": proposal,
        "sampler": sampler,
        "n_replicates": n_replicates,
        "n_angles_dim": n,
        "cv_per_sample_nominal": cv_nominal,
        "cv_per_sample_mixture": cv_mixture,
        "ess_weights": ess_weights,
        "ess_estimator": ess_terms,
        "rtol": rtol,
        "control_variate": bool(control_variate),
        "n_exact_tails": int(n_exact),
        "n_spa_tails": int(n_spa[0]),
    }
    if control_variate:
        x = (store.log_w[pick_pos] + pick_ex).ravel()
        y = allt[pick_pos].ravel()
        sh = max(x.max(), y.max())
        px, py = np.exp(x - sh), np.exp(y - sh)
        with np.errstate(invalid="ignore", divide="ignore"):
            corr = float(np.corrcoef(px, py)[0, 1]) if px.size > 2 else float("nan")
            rel = np.abs(np.expm1(y - x))
        details.update({
            "cv_spa_term": cv_stats["a"],
            "cv_correction_term": cv_stats["b"],
            "cv_spa_samples": int(n_used),
            "cv_exact_samples": int(x.size),
            "cv_correlation": corr,
            "cv_max_rel_spa_error": float(np.max(np.where(np.isfinite(rel), rel, 0.0))),
        })
    if mix_info:
        details["angle_modes"] = mix_info["modes"]
        details["log_h_at_modes"] = mix_info["log_h_at_modes"]
        details["component_weights"] = mix_info["component_weights"]
    return ReliabilityResult(
        method="exact", p_f=float(p_f), std_error=float(se), ci95=ci, n_samples=int(n_used),
        n_evaluations=int(n_exact + n_spa[0]), seconds=seconds, seed=seed_used,
        e_max=float(limit_state.e_max), component=getattr(limit_state, "component", "translation"),
        beta=float(-norm.ppf(p_f)) if 0.0 < p_f < 1.0 else None,
        diagnostics=Diagnostics(trusted=reached and ess_terms >= 50, warnings=tuple(warn),
                                details=details),
        clearance=clearance,
        extras={"target_cov": target_cov, "proposal": proposal, "ess": ess_terms},
    )
