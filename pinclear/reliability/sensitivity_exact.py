"""``p_f`` and its derivatives on the exact method's angle samples.

The saddle-point tail with analytic derivatives on every sample plus an exact correction
on a few (derivation: docs/methods.md, "Sensitivities of p_f").
"""

from __future__ import annotations

import math
import time

import numpy as np

from .._validate import choice, fraction, integer, real, resolve_seed
from .exact.estimator import CV_FIRST, _Estimate, _grown, _StratifiedSampler
from .exact.proposal import choose_proposal
from .exact.tails import conditional_log_pf_spa
from .gchisq import log_ball_exceedance
from .protocols import ConditionallyGaussian, require
from .saddlepoint import log_spa_gradient_rows
from .sensitivity_common import (
    _CHUNK,
    DEFAULT_EXACT_SAMPLES,
    EXACT_FRACTION,
    EXACT_ROW_COST,
    EXACT_RTOL,
    MAGNITUDES,
    STEP,
    STEP_FLOOR,
    SensitivityEstimate,
    _estimate,
    _random_contact,
)

__all__ = ["exact_sensitivities"]


def _sym_outer(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``x y^T + y x^T`` over the leading axes of ``(..., 3)`` arrays."""
    xy = x[..., :, None] * y[..., None, :]
    return xy + np.swapaxes(xy, -1, -2)


def _columns(limit_state, a: np.ndarray):
    """Joint ``j``'s measured screw columns at the angle rows ``a`` ``(N, n)``:
    ``d mu / d m_k`` per magnitude ``k`` (``(N, n, 3)``), their derivatives in the angle
    for ``k = 1, 3``, ``dg/dm_2 = 1 + cv a`` and ``dg/dcov = m_2 a``."""
    res = limit_state.clearances
    n = res.n_joints
    g = res.angles(a)
    c, s = np.cos(g)[:, :, None], np.sin(g)[:, :, None]  # (N, n, 1)
    b = np.moveaxis(limit_state.rows.reshape(3, n, 6), 0, 1)  # (n, 3, 6)
    vec = {  # d mu / d m_k per joint, (N, n, 3)
        0: np.broadcast_to(b[:, :, 2], (a.shape[0], n, 3)),
        4: np.broadcast_to(b[:, :, 5], (a.shape[0], n, 3)),
        1: c * b[:, :, 0] + s * b[:, :, 1],
        3: c * b[:, :, 3] + s * b[:, :, 4],
    }
    turn = {1: -s * b[:, :, 0] + c * b[:, :, 1], 3: -s * b[:, :, 3] + c * b[:, :, 4]}
    return vec, turn, 1.0 + res.cov * a, res.means[:, 2] * a


def _gaussian_derivatives(limit_state, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``dmu/dtheta (P, N, 3)`` and ``dS/dtheta (P, N, 3, 3)`` for ``theta`` = every mean
    (row-major ``(n, 5)``) then the common cov, in closed form at the angle rows ``a``.

    With joint ``j``'s measured screw columns ``b_k``, ``c, s = cos g, sin g``,
    ``r_1 = c b_0 + s b_1``, ``r_3 = c b_3 + s b_4`` (``r'`` their derivatives in ``g``)
    and ``g = m_2 (1 + cv a)``, the conditional Gaussian (CONVENTIONS 8) is
    ``mu = sum_j m_0 b_2 + m_4 b_5 + m_1 r_1 + m_3 r_3`` and
    ``S = sum_j cv^2 Q_j`` (plus the actuators), ``Q_j = m_0^2 b_2 b_2^T + m_4^2 b_5 b_5^T
    + m_1^2 r_1 r_1^T + m_3^2 r_3 r_3^T``. (:func:`_contracted` gives the same
    derivatives already contracted with the tail's gradient, without these arrays.)
    """
    res = limit_state.clearances
    n = res.n_joints
    a = np.atleast_2d(a)
    m, cv = res.means, res.cov
    vec, turn, dg, dgc = _columns(limit_state, a)
    outer = {k: v[..., :, None] * v[..., None, :] for k, v in vec.items()}  # (N, n, 3, 3)
    dmu = np.empty((n, 5, a.shape[0], 3))
    ds = np.empty((n, 5, a.shape[0], 3, 3))
    for k in (0, 1, 3, 4):
        dmu[:, k] = np.moveaxis(vec[k], 1, 0)
        ds[:, k] = np.moveaxis((2.0 * m[:, k] * cv**2)[:, None, None] * outer[k], 1, 0)
    mu_g = m[:, 1, None] * turn[1] + m[:, 3, None] * turn[3]  # d mu / d g, (N, n, 3)
    s_g = (cv**2)[:, None, None] * (
        (m[:, 1] ** 2)[:, None, None] * _sym_outer(turn[1], vec[1])
        + (m[:, 3] ** 2)[:, None, None] * _sym_outer(turn[3], vec[3])
    )  # d S / d g, (N, n, 3, 3)
    dmu[:, 2] = np.moveaxis(dg[:, :, None] * mu_g, 1, 0)
    ds[:, 2] = np.moveaxis(dg[:, :, None, None] * s_g, 1, 0)
    q = sum((m[:, k] ** 2)[:, None, None] * outer[k] for k in (0, 1, 3, 4))  # Q_j, (N, n, 3, 3)
    mu_cov = np.einsum("nj,nji->ni", dgc, mu_g)
    s_cov = np.einsum("nj,njik->nik", dgc, s_g) + np.einsum("j,njik->nik", 2.0 * cv, q)
    dmu = np.concatenate([dmu.reshape(5 * n, a.shape[0], 3), mu_cov[None]])
    ds = np.concatenate([ds.reshape(5 * n, a.shape[0], 3, 3), s_cov[None]])
    return dmu, ds


#: Pairs of screw columns whose ``b_i^T G b_k`` the contraction needs, per joint: the
#: axial ones (``b_2``, ``b_5``: ``Bz``, ``bz``), then the radial pairs of ``Bxy``
#: (``b_0, b_1``) and ``bxy`` (``b_3, b_4``) side by side.
_PAIRS = ((2, 2), (5, 5), (0, 0), (3, 3), (0, 1), (3, 4), (1, 1), (4, 4))
_UNIQUE = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))
_ORDER = [2, 5, 0, 3, 1, 4]


def _contracted(limit_state, a: np.ndarray, grad: np.ndarray, gcov: np.ndarray) -> np.ndarray:
    """``grad . dmu/dtheta + tr(gcov dS/dtheta)`` ``(P, N)`` for the parameters of
    :func:`_gaussian_derivatives`, with ``gcov`` ``(N, 3, 3)`` symmetric: the same closed
    form contracted joint by joint, with no ``(P, N, 3, 3)`` array. The rows only see
    the constant screw columns ``b_i`` through ``grad . b_i`` and ``b_i^T G b_k``; then
    ``v = c b_0 + s b_1``, ``t = -s b_0 + c b_1`` give ``v^T G v = c^2 G_00 + 2 c s G_01
    + s^2 G_11``, ``t^T G v = c s (G_11 - G_00) + (c^2 - s^2) G_01`` and ``tr(G (t v^T +
    v t^T)) = 2 t^T G v``."""
    res = limit_state.clearances
    n = res.n_joints
    m = res.means[:, :, None]  # joint-major (n, ., N) arrays throughout: contiguous
    cv, cv2 = res.cov[:, None], res.cov[:, None] ** 2
    b = limit_state.rows.reshape(3, n, 6)
    cols = np.swapaxes(b[:, :, _ORDER], 1, 2).reshape(3, -1)  # (3, 6n)
    gt = np.ascontiguousarray(grad.T)
    lin = (cols[0, :, None] * gt[0] + cols[1, :, None] * gt[1] + cols[2, :, None] * gt[2]).reshape(6, n, -1)
    w = np.empty((len(_PAIRS), n, 6))
    for u, (p, q) in enumerate(_UNIQUE):
        for k, (i, j) in enumerate(_PAIRS):
            w[k, :, u] = b[p, :, i] * b[q, :, j] + (b[q, :, i] * b[p, :, j] if p != q else 0.0)
    g6 = np.stack([gcov[:, p, q] for p, q in _UNIQUE])  # (6, N)
    quad = np.einsum("ku,un->kn", w.reshape(-1, 6), g6).reshape(len(_PAIRS), n, -1)  # no BLAS threads
    q_ax, qa, qb, qc = quad[0:2], quad[2:4], quad[4:6], quad[6:8]
    at = np.ascontiguousarray(a.T)
    g = res.angles(a).T
    c, s = np.cos(g), np.sin(g)
    cc, ss, cs = c * c, s * s, c * s
    m_ax, m_r = m[:, [0, 4]].transpose(1, 0, 2), m[:, [1, 3]].transpose(1, 0, 2)  # (2, n, 1)
    vgv = cc * qa + 2.0 * cs * qb + ss * qc  # radial v^T G v, (2, n, N)
    tgv = cs * (qc - qa) + (cc - ss) * qb
    d_ax = lin[0:2] + 2.0 * m_ax * cv2 * q_ax
    d_r = c * lin[2:4] + s * lin[4:6] + 2.0 * m_r * cv2 * vgv
    angle = (m_r * (c * lin[4:6] - s * lin[2:4]) + 2.0 * cv2 * m_r * m_r * tgv).sum(axis=0)
    tr_q = (m_ax * m_ax * q_ax + m_r * m_r * vgv).sum(axis=0)  # tr(G Q_j), (n, N)
    d_cov = (m[:, 2] * at * angle + 2.0 * cv * tr_q).sum(axis=0)
    out = np.stack([d_ax[0], d_r[0], (1.0 + cv * at) * angle, d_r[1], d_ax[1]], axis=1)  # (n, 5, N)
    return np.vstack([out.reshape(5 * n, -1), d_cov[None]])


def _rows(limit_state, a, p, grad, gcov, d_emax) -> np.ndarray:
    """``[p, dp/de_max, dp/dcov, dp/ds_j (n), dp/dm (5n)]`` per angle row ``(P + 2, N)``
    from the tail's derivatives ``grad = dp/dmu``, ``gcov = dp/dS`` at those rows."""
    d_theta = _contracted(limit_state, a, grad, gcov)
    res = limit_state.clearances
    n = res.n_joints
    d_means = d_theta[:-1].reshape(n, 5, -1)
    d_scale = np.einsum("jk,jkn->jn", res.means[:, MAGNITUDES], d_means[:, MAGNITUDES])
    return np.vstack([p, d_emax, d_theta[-1:], d_scale, d_theta[:-1]])


def _spa_terms(limit_state, a):
    """``log p`` and ``[1, d log p / dtheta ...]`` ``(P + 2, N)`` of the saddle-point tail
    at every angle row, from its analytic first derivatives (one tail's work per row),
    and the conditional Gaussians and tail gradients ``(mean, cov, d/dmean, d/dcov)``."""
    parts = []
    for lo in range(0, a.shape[0], _CHUNK):
        rows = a[lo : lo + _CHUNK]
        mean, cov = limit_state.conditional_gaussian(rows)
        lp, grad, gcov, d_r = log_spa_gradient_rows(mean, cov, np.full(rows.shape[0], limit_state.e_max))
        parts.append(
            (lp, _rows(limit_state, rows, np.ones(rows.shape[0]), grad, gcov, d_r), mean, cov, grad, gcov)
        )
    if len(parts) == 1:
        return parts[0]
    return tuple(np.concatenate([p[i] for p in parts], axis=1 if i == 1 else 0) for i in range(6))


def _exact_terms(limit_state, a, spa, gen):
    """Exact-minus-saddle-point terms ``(P + 2, m)`` at the angle rows ``a``, each relative
    to ``exp(ref)`` (``ref`` the larger of the row's two log tails), with ``ref`` and the
    exact log tails: one random direction per row.

    Along ``d = V diag(sigma) xi`` (``xi ~ N(0, I)``, ``cov = V diag(lam) V^T``,
    ``sigma = STEP sqrt(lam)``) three exact tails give ``a = d . g_e`` and ``b = d^T H_e
    d`` by central differences of ``log p`` (``(e^f)'' = e^f (f'' + f'^2)``); the
    saddle-point tail's own ``d . g_s`` and ``d^T (2 G_s) d`` (``G_s = dp_s/dS``) are
    subtracted, and ``E[a xi] = diag(sigma) V^T g``, ``E[b (xi xi^T - I) / 2] = diag(sigma)
    V^T H V diag(sigma)`` turn the differences into unbiased estimates of ``g_e - g_s``
    and ``H_e - 2 G_s``; the heat identity ``dp_e/dS = H_e / 2`` and the scale
    invariance of the ball tail finish the exact derivatives.
    """
    e_max = limit_state.e_max
    lp_s, mean, cov, g_s, gc_s = spa
    k = a.shape[0]
    lam, vec = np.linalg.eigh(0.5 * (cov + np.swapaxes(cov, -1, -2)))
    sigma = STEP * np.sqrt(np.maximum(np.maximum(lam, STEP_FLOOR * lam[:, -1:]), 1e-300))
    xi = gen.standard_normal((k, 3))
    d = np.einsum("nij,nj->ni", vec, sigma * xi)
    pts = np.stack([mean, mean + d, mean - d])
    f0, fp, fm = log_ball_exceedance(pts, np.broadcast_to(cov, (3,) + cov.shape), e_max, rtol=EXACT_RTOL)
    seen = np.isfinite(f0) & np.isfinite(fp) & np.isfinite(fm)  # else p_e = 0 near the row
    with np.errstate(invalid="ignore"):  # -inf - -inf off the seen rows, discarded
        fa = np.where(seen, 0.5 * (fp - fm), 0.0)
        fb = np.where(seen, fp - 2.0 * f0 + fm + fa * fa, 0.0)
    ref = np.fmax(f0, lp_s)
    ref = np.where(np.isfinite(ref), ref, 0.0)
    p_e, p_s = np.exp(f0 - ref), np.exp(lp_s - ref)
    da = p_e * fa - p_s * np.einsum("ni,ni->n", d, g_s)
    db = p_e * fb - 2.0 * p_s * np.einsum("ni,nij,nj->n", d, gc_s, d)
    grad = np.einsum("nij,nj->ni", vec, da[:, None] * xi / sigma)
    inner = 0.5 * db[:, None, None] * (xi[:, :, None] * xi[:, None, :] - np.eye(3))
    hess = np.einsum("nij,njk,nlk->nil", vec, inner / (sigma[:, :, None] * sigma[:, None, :]), vec)
    d_emax = -(np.einsum("ni,ni->n", mean, grad) + np.einsum("nij,nij->n", hess, cov)) / e_max
    return _rows(limit_state, a, p_e - p_s, grad, 0.5 * hess, d_emax), ref, f0


class _DerivativeTails:
    """The tails that :class:`~.exact.estimator._StratifiedSampler` asks for, with the
    derivatives: each saddle-point tail also gives its derivative rows (kept in the
    order the sampler stores its points), each exact tail (a control-variate pick) the
    exact-minus-saddle-point terms of :func:`_exact_terms` (rows kept as they are drawn:
    see docs/methods.md, "Sensitivities of p_f", for the one-pass alternative)."""

    def __init__(self, limit_state, gen: np.random.Generator | None = None):
        self.limit_state, self.gen = limit_state, gen  # gen: the random directions
        self.rows: list[tuple[np.ndarray, np.ndarray]] = []  # (log p, (P + 2, batch)) per batch
        self.corr: list[np.ndarray] = []  # (P + 2, R * picks) per batch of picks
        self.ref: list[np.ndarray] = []
        self.n_spa = self.n_exact = 0

    def spa(self, a: np.ndarray) -> np.ndarray:
        """Saddle-point log tails at the rows ``a``; their derivative rows are kept."""
        self.n_spa += a.shape[0]
        lp, rel = _spa_terms(self.limit_state, a)[:2]
        self.rows.append((lp, rel))
        return lp

    def exact(self, a: np.ndarray) -> np.ndarray:
        """Exact log tails at the rows ``a``; the correction terms are kept."""
        ls = self.limit_state
        mean, cov = ls.conditional_gaussian(a)
        lp, grad, gcov, _ = log_spa_gradient_rows(mean, cov, np.full(a.shape[0], ls.e_max))
        corr, ref, f0 = _exact_terms(ls, a, (lp, mean, cov, grad, gcov), self.gen)
        self.corr.append(corr)
        self.ref.append(ref)
        self.n_exact += 3 * a.shape[0]
        return f0


def _replicates(s, tails: _DerivativeTails, p_only: bool = False) -> tuple[np.ndarray, np.ndarray, float]:
    """Per replicate the two terms ``(P + 2, R)`` of every estimate (``p_only``: of
    ``p_f`` alone), relative to ``exp(shift)``, combined as the exact estimator combines
    ``p_f``: ``A_r = sum_k alpha_k mean_i t_rki`` over replicate ``r``'s points of
    stratum ``k`` (saddle-point terms) and ``B_r`` the mean of its exact corrections."""
    store, R, K = s.store, s.R, s.alphas.size
    lp = np.concatenate([r[0] for r in tails.rows])
    if p_only:
        rel = np.ones((1, lp.size))
    else:
        rel = np.concatenate([r[1] for r in tails.rows], axis=1)
    corr = np.concatenate([c[: rel.shape[0]].reshape(rel.shape[0], R, -1) for c in tails.corr], axis=2)
    ref = np.concatenate([r.reshape(R, -1) for r in tails.ref], axis=1)
    log_t = store.log_w + lp
    log_c = store.log_w[s.pick_pos] + ref
    shift = float(max(np.max(log_t), np.max(log_c)))
    shift = shift if math.isfinite(shift) else 0.0
    w = np.exp(log_t - shift)
    t = np.where(w > 0.0, rel * w, 0.0)
    # the points of a group lie in runs (per batch, stratum and replicate): sum the runs
    starts = np.flatnonzero(np.r_[True, store.group[1:] != store.group[:-1]])
    runs = np.add.reduceat(t, starts, axis=1)
    to_group = np.zeros((starts.size, R * K))
    to_group[np.arange(starts.size), store.group[starts]] = 1.0
    a_rep = ((runs @ to_group).reshape(-1, R, K) / store.counts) @ s.alphas
    b_rep = (corr * np.exp(log_c - shift)).mean(axis=2)
    return a_rep, b_rep, shift


def _sampled(s, tails, n_samples, target_cov, max_samples):
    """Sample a fixed ``n_samples`` (``EXACT_FRACTION`` of them, at least one per
    replicate, also exact), or until the relative standard error of ``p_f`` is at most
    ``target_cov``, growing the points and the picks as the exact estimator does
    (``_to_target``). Returns ``(A, B, shift, reached)`` of :func:`_replicates`."""
    R = s.R
    if target_cov is None:
        n_c = int(math.ceil(n_samples / R))
        s.extend(n_c, min(n_c, max(1, int(math.ceil(n_c * EXACT_FRACTION)))))
        return (*_replicates(s, tails), True)
    n_c, n_e = CV_FIRST, 1
    while True:
        s.extend(n_c, n_e)
        a_rep, b_rep, _ = _replicates(s, tails, p_only=True)
        rep = a_rep[0] + b_rep[0]
        p, se = float(rep.mean()), float(rep.std(ddof=1)) / math.sqrt(R)
        reached = p > 0.0 and se <= target_cov * p
        grown = _grown(n_c, _Estimate(p, se, {}), target_cov)
        can_c = grown * R <= max_samples
        gain_a = float(a_rep[0].var(ddof=1)) / n_c
        gain_b = float(b_rep[0].var(ddof=1)) / (n_e * EXACT_ROW_COST)
        if reached or not (can_c or n_e < n_c):
            return (*_replicates(s, tails), reached)
        if n_e < n_c and (gain_b > gain_a or not can_c):
            n_e *= 2
        else:
            n_c = grown


def exact_sensitivities(
    limit_state,
    *,
    n_samples: int = DEFAULT_EXACT_SAMPLES,
    target_cov: float | None = None,
    max_samples: int = 1_048_576,
    seed: int | None = 0,
    rng: np.random.Generator | None = None,
    importance: str = "auto",
    n_replicates: int = 32,
    n_pilot: int = 512,
) -> SensitivityEstimate:
    """``p_f`` and its derivatives by differentiating the exact conditional tail.

    The angle samples are those of the exact method (:func:`~.exact.conditional_exact`):
    its proposal, stratified per mixture component, randomised QMC with
    ``n_replicates`` independent scrambles; every standard error is the spread of the
    replicate estimates.

    Args:
        limit_state: A :class:`~.protocols.ConditionallyGaussian` limit state whose
            clearance means and covs can be replaced (a
            :class:`~pinclear.limit_state.ClearanceLimitState`).
        n_samples: Angle samples (rounded up to a multiple of ``n_replicates``); each
            costs one saddle-point tail with its derivatives, and one in 256 (at least
            one per replicate) also three exact tails, whatever the number of parameters.
        target_cov: Instead, sample until the relative standard error of ``p_f`` is at
            most this (the points and the exact picks grow as in the exact method), up
            to ``max_samples`` angle samples.
        max_samples: Cap on angle samples with ``target_cov``.
        seed: Seed of the angle samples (used when ``rng`` is None).
        rng: A ``numpy.random.Generator`` to draw from instead (wins over ``seed``).
        importance: ``"auto"``, ``"on"`` or ``"off"``: the exact method's angle proposal.
        n_replicates: Independent scrambles of the Sobol' points.
        n_pilot: Pilot size of the proposal search (as in the exact method).
    """
    require(limit_state, ConditionallyGaussian, "sensitivity (exact)")
    _random_contact(limit_state, "exact sensitivities")
    n_samples = integer("n_samples", n_samples, minimum=2)
    if target_cov is not None:
        fraction("target_cov", target_cov)
    max_samples = integer("max_samples", max_samples, minimum=16)
    n_replicates = integer("n_replicates", n_replicates, minimum=2)
    n_pilot = integer("n_pilot", n_pilot, minimum=16)
    choice("importance", importance, ("auto", "off", "on"))
    real("e_max", limit_state.e_max, low=0.0, low_open=True, unit="m or rad")
    gen, seed_used = resolve_seed(seed, rng)
    start = time.perf_counter()
    n = int(np.asarray(limit_state.angle_indices).size)

    def log_p(a):
        return conditional_log_pf_spa(limit_state, a)

    prop = choose_proposal(log_p, n, n_pilot, importance, gen, limit_state.angle_periods)
    rows = (n_samples if target_cov is None else max_samples) // n_replicates + 1
    tails = _DerivativeTails(limit_state)
    s = _StratifiedSampler(  # the exact method's points for the seed
        tails,
        prop,
        n,
        gen=gen,
        n_replicates=n_replicates,
        sampler="sobol",
        control_variate=True,
        max_rows=rows,
    )
    tails.gen = np.random.default_rng(gen.integers(2**63))
    a_rep, b_rep, shift, reached = _sampled(s, tails, n_samples, target_cov, max_samples)
    rep, scale = a_rep + b_rep, math.exp(shift)
    est = rep.mean(axis=1) * scale
    se = rep.std(axis=1, ddof=1) / math.sqrt(n_replicates) * scale
    var_a, var_b = float(a_rep[0].var(ddof=1)), float(b_rep[0].var(ddof=1))
    details = {
        "proposal": prop.kind,
        "n_replicates": n_replicates,
        "n_strata": len(s.strata),
        "spa_tails": tails.n_spa,
        "exact_tails": tails.n_exact,
        "correction_variance_share": var_b / (var_a + var_b) if var_a + var_b > 0 else 0.0,
        "target_cov": target_cov,
        "reached": reached,
    }
    n_j = limit_state.clearances.n_joints
    return _estimate("exact", est, se, n_j, int(s.store.log_w.size), seed_used, start, details)
