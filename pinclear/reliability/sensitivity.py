"""Derivatives of ``p_f`` with respect to the clearance model, on the samples of ``p_f`` itself.

Every clearance parameter is ``x = m (1 + c xi)`` (CONVENTIONS 3); the derivatives are
taken with respect to ``m`` at fixed ``c``, a common shift of every joint's ``c``, and
``e_max``. :func:`mc_sensitivities` weighs the Monte Carlo failures by their
likelihood-ratio scores; :func:`exact_sensitivities` (in :mod:`.sensitivity_exact`)
differentiates the exact method's conditional tails; :func:`mean_square_shares` splits
``E[e_T^2]`` per joint in closed form. Derivations: docs/methods.md, "Sensitivities of p_f".
"""

from __future__ import annotations

import time

import numpy as np

from .._validate import integer, resolve_seed
from ..errors import InvalidParameterError
from ..limit_state.linear import squared_threshold
from .protocols import LinearLimitState, require
from .sensitivity_common import (
    _CHUNK,
    DEFAULT_EXACT_SAMPLES,
    DEFAULT_MC_SAMPLES,
    MAGNITUDES,
    PARAMETERS,
    SensitivityEstimate,
    _estimate,
    _independent_normals,
    _mean_score,
    _moments,
    _random_contact,
    perturbed,
)
from .sensitivity_exact import exact_sensitivities

__all__ = [
    "DEFAULT_EXACT_SAMPLES",
    "DEFAULT_MC_SAMPLES",
    "PARAMETERS",
    "SensitivityEstimate",
    "exact_sensitivities",
    "mc_sensitivities",
    "mean_square_shares",
    "perturbed",
]


def _pose_errors(states, rows, act, u):
    """Measured errors ``(k, P, 3)`` of every pose on the samples ``u`` (one product)."""
    if len(states) == 1:
        return states[0].errors(u)[:, None, :]
    res = states[0].clearances
    err = res.screws(u).reshape(u.shape[0], -1) @ rows
    if act.shape[0]:
        err += res.actuator_errors(u) @ act
    return err.reshape(u.shape[0], len(states), 3)


def _score_sums(u, value, res):
    """Sums and sums of squares over the samples of ``[value, e_max-term, cov-term,
    joint-scale terms (n), mean terms (5n)]`` (each term ``value * score``). Only the
    samples with ``value > 0`` (the failures) contribute, so only they are scored."""
    n, means, cov = res.n_joints, res.means, res.cov
    hit = value > 0.0
    head = np.array([value.sum()]), np.array([value @ value])
    u, value = u[hit], value[hit]
    k = u.shape[0]
    xi = u[:, : 5 * n].reshape(k, n, 5)
    s_mean = _mean_score(xi, means, cov)
    with np.errstate(divide="ignore", invalid="ignore"):
        s_cov = np.where(cov[None, :, None] > 0.0, (xi * xi - 1.0) / cov[None, :, None], 0.0).sum(axis=(1, 2))
    # m d log f / dm per magnitude: the score of scaling that magnitude's mean
    scaled = np.nan_to_num(s_mean[:, :, MAGNITUDES] * means[None][:, :, MAGNITUDES]).sum(axis=2)  # (k, n)
    mag = scaled.sum(axis=1)
    act = u[:, 5 * n :]
    if act.shape[1]:
        mag = mag + ((act * act - 1.0) * (res.sigma_q > 0.0)).sum(axis=1)
    scores = np.concatenate([-mag[:, None], s_cov[:, None], scaled, s_mean.reshape(k, 5 * n)], axis=1)
    return np.concatenate([head[0], value @ scores]), np.concatenate(
        [head[1], (value * value) @ (scores * scores)]
    )


def mc_sensitivities(
    limit_state,
    *,
    weights=None,
    n_samples: int = DEFAULT_MC_SAMPLES,
    seed: int | None = 0,
    rng: np.random.Generator | None = None,
    chunk_size: int = _CHUNK,
) -> SensitivityEstimate:
    """Monte Carlo ``p_f`` and its derivatives by likelihood-ratio weights (one pass).

    With the same seed the samples, hence ``p_f``, are those of
    :func:`pinclear.reliability.mc.monte_carlo`.

    Args:
        limit_state: A :class:`~.protocols.LinearLimitState` (e.g. a
            :class:`~pinclear.limit_state.ClearanceLimitState`), or a sequence of them
            sharing one clearance model (then, with ``weights``, the weighted average
            ``sum_i w_i p_i / sum_i w_i``, e.g. a GRI, on common random numbers).
        weights: One non-negative weight per limit state (default equal).
        n_samples: Number of samples.
        seed: Seed of the randomness when ``rng`` is not given.
        rng: Generator of the randomness (wins over ``seed``).
        chunk_size: Samples per vectorised chunk (does not change the answer).
    """
    _independent_normals(limit_state, "sensitivity (mc)")
    from .batch import check_common_model

    states = [limit_state] if not isinstance(limit_state, (list, tuple)) else list(limit_state)
    check_common_model(states, "sensitivity (mc)")
    w = np.ones(len(states)) if weights is None else np.asarray(weights, dtype=float).ravel()
    if w.shape != (len(states),) or not np.all(np.isfinite(w)) or np.any(w < 0) or not w.sum() > 0:
        raise InvalidParameterError(f"weights must be {len(states)} finite numbers >= 0 with a positive sum")
    w = w / w.sum()
    n_samples = integer("n_samples", n_samples)
    chunk_size = integer("chunk_size", chunk_size)
    if len(states) > 1:
        chunk_size = max(256, min(chunk_size, 4_000_000 // (3 * len(states))))
    gen, seed_used = resolve_seed(seed, rng)
    first = states[0]
    res = first.clearances
    rows = np.hstack([ls.rows.T for ls in states])
    act = np.hstack([ls.actuator_rows.T for ls in states])
    e2 = squared_threshold(first.e_max)
    start = time.perf_counter()
    sums = sums2 = 0.0
    done = 0
    while done < n_samples:
        k = min(chunk_size, n_samples - done)
        u = gen.standard_normal((k, first.dim))
        err = _pose_errors(states, rows, act, u)
        value = (np.einsum("kpi,kpi->kp", err, err) > e2) @ w
        add, add2 = _score_sums(u, value, res)
        sums = sums + add
        sums2 = sums2 + add2
        done += k
    mean, se = _moments(np.asarray(sums), np.asarray(sums2), done)
    mean[1] /= first.e_max
    se[1] /= first.e_max
    return _estimate("mc", mean, se, res.n_joints, done, seed_used, start, {})


def _joint_moments(means: np.ndarray, cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``E[de_j]`` ``(n, 6)`` and ``E[de_j de_j^T]`` ``(n, 6, 6)`` in closed form.

    With ``g ~ N(mg, sg^2)``: ``E cos g = cos mg e^{-sg^2/2}``, ``E cos^2 g = (1 + cos 2mg
    e^{-2 sg^2}) / 2``, ``E sin g cos g = sin 2mg e^{-2 sg^2} / 2``; the magnitudes are
    independent with ``E x = m``, ``E x^2 = m^2 (1 + c^2)``.
    """
    m1, m3 = means[:, 1], means[:, 3]
    mg, sg = means[:, 2], np.abs(means[:, 2] * cov)
    d1, d2 = np.exp(-0.5 * sg**2), np.exp(-2.0 * sg**2)
    ec, es = np.cos(mg) * d1, np.sin(mg) * d1
    ecc, ess, ecs = (
        0.5 * (1 + np.cos(2 * mg) * d2),
        0.5 * (1 - np.cos(2 * mg) * d2),
        0.5 * np.sin(2 * mg) * d2,
    )
    sq = means**2 * (1.0 + cov[:, None] ** 2)  # E x^2 per parameter
    mean = np.stack([m1 * ec, m1 * es, means[:, 0], m3 * ec, m3 * es, means[:, 4]], axis=1)
    # de = [r c, r s, z, t c, t s, y] with r=Bxy, t=bxy, z=Bz, y=bz
    # independent factors multiply their means; shared ones (the angle, a magnitude with
    # itself) need their second moments
    second = np.einsum("ja,jb->jab", mean, mean)
    trig = np.array([[ecc, ecs], [ecs, ess]]).transpose(2, 0, 1)  # E[(c, s)(c, s)^T], (n, 2, 2)
    mags = {(0, 0): sq[:, 1], (3, 3): sq[:, 3], (0, 3): m1 * m3, (3, 0): m1 * m3}
    for (i, k), mag in mags.items():  # the radial blocks: columns (0, 1) for Bxy, (3, 4) for bxy
        second[:, i : i + 2, k : k + 2] = mag[:, None, None] * trig
    second[:, 2, 2] = sq[:, 0]
    second[:, 5, 5] = sq[:, 4]
    return mean, second


def mean_square_shares(limit_state) -> dict:
    """``E[e_T^2]`` and each joint's exact share of it (closed form, no sampling).

    With ``e = sum_j e_j``, ``e_j = B_j de_j`` the measured rows of joint ``j``'s
    columns of the error map, ``E[e_T^2] = sum_j E[e . e_j]`` and
    ``E[e . e_j] = tr(B_j Cov(de_j) B_j^T) + E[e_j] . E[e]`` (joints independent): the
    shares sum to one (a joint whose mean offset cancels the others' can have a
    negative share). The actuator errors (zero mean) add ``tr(A A^T) sigma_q^2``.

    Returns:
        ``{"mean_square": E[e_T^2], "shares": (n,) , "covariance_shares": (n,)
        (shares of tr Cov(e), non-negative), "actuator_share": float}``.
    """
    require(limit_state, LinearLimitState, "variance shares")
    _random_contact(limit_state, "variance shares")
    res = limit_state.clearances
    n = res.n_joints
    b = limit_state.rows.reshape(3, n, 6)
    mean, second = _joint_moments(res.means, res.cov)
    cov_de = second - np.einsum("ja,jb->jab", mean, mean)
    e_j = np.einsum("rjk,jk->jr", b, mean)  # (n, 3)
    e_mean = e_j.sum(axis=0)
    tr_cov = np.einsum("rja,jab,rjb->j", b, cov_de, b)
    act = limit_state.actuator_rows * res.sigma_q if res.sigma_q.size else np.zeros((3, 0))
    act_tr = float(np.sum(act * act))
    contrib = tr_cov + e_j @ e_mean
    total = float(contrib.sum() + act_tr)
    cov_total = float(tr_cov.sum() + act_tr)
    return {
        "mean_square": total,
        "shares": contrib / total,
        "covariance_shares": tr_cov / cov_total if cov_total > 0 else np.zeros(n),
        "actuator_share": act_tr / total,
    }
