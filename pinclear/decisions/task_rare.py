"""Rare task failures under the fixed assumption: importance sampling of the union.

Given the clearance angles ``a``, every pose's error is affine in the same Gaussian
inputs ``g`` (the clearance magnitudes and actuator errors, CONVENTIONS 8)::

    e_t = m_t(a) + B_t(a) g,   g ~ N(0, I),   C_t = B_t B_t^T,

so ``P(any pose fails | a)`` is the probability of a union of ellipsoid exteriors
``||m_t + B_t g|| > e_max`` for one Gaussian vector. The estimator samples

- the angles from the exact method's proposal (:func:`pinclear.reliability.exact.proposal.choose_proposal`
  on ``log sum_t p_t(a)``, the saddle-point upper bound of the conditional union; the
  nominal density where that is even), with the weight ``phi(a) / q(a)``;
- given ``a``, ``g`` from a defensive mixture of shifted standard normals
  ``N(B_t^T v, I)``: for every pose the design point ``e*`` of its ball exterior (the
  point of the sphere ``||e|| = e_max`` nearest to ``m_t`` in ``C_t``'s metric, by the
  secular equation) and its mirror image across the major axis, with
  ``v = C_t^+ (e* - m_t)``; component masses ``Phi(-delta)`` with ``delta^2 = v^T C_t v``;
  the standard normal keeps the share ``DEFENSIVE``.

The likelihood ratio of a shifted component is ``exp(v . (e_t - m_t) - v^T C_t v / 2)``
(``delta = B^T v`` gives ``delta . g = v . (e_t - m_t)`` and ``|delta|^2 = v^T C_t v``),
exact for any ``v``: the design points shape the variance only. Each sample's term
``phi(a)/q(a) 1[union] / (q(g|a)/phi(g))`` is i.i.d., bounded by ``10 phi(a)/q(a)``;
the standard error is their sample spread.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.special import log_ndtr, logsumexp

from ..reliability.exact.proposal import choose_proposal
from ..reliability.exact.tails import conditional_log_pf_spa

__all__ = ["UnionEstimate", "gaussian_rows", "union_importance"]

#: Share of the standard normal in the magnitude mixture (bounds the weight by 10).
DEFENSIVE = 0.1
#: Elements of the per-chunk ``(rows, poses, 3, 3)`` arrays (memory bound).
_ELEMENTS = 2_000_000
#: Bisection steps of the secular equation (the point is projected onto the sphere after).
_BISECT = 24
#: Poses that get mixture components: those whose saddle-point ``p_t`` on the pilot is
#: within ``SCREEN`` of the largest, at most ``MAX_POSES`` of them (dropping a pose's
#: components costs variance, never bias: the union is checked at every pose).
SCREEN = 1e-4
MAX_POSES = 24


@dataclass(frozen=True)
class UnionEstimate:
    """``P(any pose fails)`` by importance sampling.

    Attributes:
        p_f: The estimate.
        std_error: Its standard error (sample spread of i.i.d. terms).
        n_samples: Samples (angle and magnitude draws, one each).
        angle_proposal: ``"nominal"`` or ``"mixture"``.
        n_hits: Samples in the union.
        cv_terms: Coefficient of variation of the per-sample terms.
        per_pose_pf, per_pose_std_error: ``(P,)`` each pose's ``p_f`` on the same
            weighted samples, and its standard error.
        p_f_independent, std_error_independent: ``1 - prod(1 - p_t)`` from them, with a
            delta-method standard error over the shared samples.
        n_component_poses: Poses that got mixture components (see ``SCREEN``).
    """

    p_f: float
    std_error: float
    n_samples: int
    angle_proposal: str
    n_hits: int
    cv_terms: float
    per_pose_pf: np.ndarray = field(repr=False)
    per_pose_std_error: np.ndarray = field(repr=False)
    p_f_independent: float
    std_error_independent: float
    n_component_poses: int = 0


def gaussian_rows(ls, angle_u: np.ndarray) -> np.ndarray:
    """``B(a)``: ``(N, 3, dim)`` derivative of the measured error in ``u`` at fixed angles.

    The angle columns are zero; the others are those of
    :meth:`pinclear.limit_state.ClearanceLimitState.error_jacobian`, which do not
    depend on the Gaussian inputs.
    """
    res = ls.clearances
    n = res.n_joints
    g = res.angles(np.atleast_2d(angle_u))  # (N, n)
    c, s = np.cos(g), np.sin(g)
    scale = res.means * res.cov[:, None]
    b = ls.rows.reshape(3, n, 6)
    out = np.zeros((g.shape[0], 3, ls.dim))
    out[:, :, 5 * np.arange(n)] = b[:, :, 2] * scale[:, 0]
    out[:, :, 5 * np.arange(n) + 4] = b[:, :, 5] * scale[:, 4]
    for col, k0, k1 in ((1, 0, 1), (3, 3, 4)):
        out[:, :, 5 * np.arange(n) + col] = scale[:, col] * (
            c[:, None, :] * b[None, :, :, k0] + s[:, None, :] * b[None, :, :, k1]
        )
    if ls.actuator_rows.shape[1]:
        out[:, :, 5 * n :] = ls.actuator_rows * res.sigma_q
    return out


def _design_shifts(mean: np.ndarray, cov: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """``v`` of the near design point and of its mirror image, ``(..., 2, 3)`` each, and
    ``delta^2 = v^T C v`` ``(..., 2)``.

    Near point: ``e = (I - lam C)^-1 m`` on the sphere, ``lam`` in ``(0, 1 / c_max)``
    by bisection (then projected onto the sphere: any point gives an unbiased
    estimator). Rows whose mean already fails get ``v = 0`` (the nominal density).
    """
    w, vec = np.linalg.eigh(cov)  # ascending
    w = np.maximum(w, 0.0)
    cmax = np.maximum(w[..., -1:], 1e-300)
    mu = np.einsum("...ji,...j->...i", vec, mean)  # m in the eigenbasis
    lo = np.zeros(mean.shape[:-1])
    hi = np.ones(mean.shape[:-1])  # t = lam c_max
    for _ in range(_BISECT):
        t = 0.5 * (lo + hi)
        f = np.sum((mu / (1.0 - t[..., None] * w / cmax)) ** 2, axis=-1) - radius**2
        up = f > 0.0
        hi = np.where(up, t, hi)
        lo = np.where(up, lo, t)
    e = mu / np.maximum(1.0 - lo[..., None] * w / cmax, 1e-12)
    e[..., -1] = np.where(np.abs(e[..., -1]) > 0, e[..., -1], radius)  # m = 0: pick a side
    e *= radius / np.maximum(np.linalg.norm(e, axis=-1, keepdims=True), 1e-300)
    mirror = e.copy()
    mirror[..., -1] *= -1.0
    pts = np.stack([e, mirror], axis=-2)  # (..., 2, 3) eigenbasis
    inv = np.where(w > 1e-12 * cmax, 1.0 / np.maximum(w, 1e-300), 0.0)
    v_eig = (pts - mu[..., None, :]) * inv[..., None, :]
    inside = np.linalg.norm(mean, axis=-1) < radius
    v_eig *= inside[..., None, None]
    delta2 = np.sum(v_eig**2 * w[..., None, :], axis=-1)
    v = np.einsum("...ij,...kj->...ki", vec, v_eig)
    return v, delta2


def _independent(parts, p_t: np.ndarray, npose: int, n: int) -> tuple[float, float]:
    """``1 - prod(1 - p_t)`` and its delta-method standard error: the per-sample terms
    ``w_i sum_t g_t 1[fail_ti]`` with ``g_t = prod_{s != t} (1 - p_s)``."""
    p_ind = 1.0 - float(np.prod(1.0 - p_t))
    with np.errstate(divide="ignore", invalid="ignore"):
        grad = np.where(p_t < 1.0, (1.0 - p_ind) / (1.0 - p_t), 0.0)
    total = total2 = 0.0
    for weights, bits in parts:
        v = weights * (np.unpackbits(bits, axis=1, count=npose).astype(float) @ grad)
        total += float(v.sum())
        total2 += float(v @ v)
    mean = total / n
    return p_ind, math.sqrt(max(total2 / n - mean * mean, 0.0) / max(n - 1, 1))


def _union_log_spa(states, a: np.ndarray) -> np.ndarray:
    """``log sum_t p_t(a)`` (saddle-point tails), the upper bound of the conditional union."""
    return logsumexp(np.stack([conditional_log_pf_spa(ls, a) for ls in states]), axis=0)


def _screen(states, gen: np.random.Generator, n_pilot: int) -> list[int]:
    """Indices of the poses that get mixture components (see ``SCREEN``)."""
    a = gen.standard_normal((n_pilot, states[0].clearances.n_joints))
    log_p = np.array([logsumexp(conditional_log_pf_spa(ls, a)) for ls in states])
    order = np.argsort(-log_p)
    keep = order[log_p[order] >= log_p[order[0]] + math.log(SCREEN)][:MAX_POSES]
    return sorted(int(t) for t in keep)


def _all_errors(states, u: np.ndarray) -> np.ndarray:
    """Measured errors ``(k, P, 3)`` of every pose at the samples ``u (k, dim)``."""
    res = states[0].clearances
    rows = np.hstack([ls.rows.T for ls in states])  # (6n, 3P)
    err = res.screws(u).reshape(u.shape[0], -1) @ rows
    if len(res.actuated_names):
        err += res.actuator_errors(u) @ np.hstack([ls.actuator_rows.T for ls in states])
    return err.reshape(u.shape[0], len(states), 3)


def _chunk_terms(states, comps, a: np.ndarray, log_wa: np.ndarray, gen: np.random.Generator):
    """Terms and union hits of one chunk of angle rows ``a (k, n)``; ``comps`` are the
    poses with mixture components."""
    first = states[0]
    k, nc = a.shape[0], len(comps)
    r = first.e_max
    means, covs = zip(*(states[t].conditional_gaussian(a) for t in comps), strict=True)
    mean, cov = np.stack(means, axis=1), np.stack(covs, axis=1)  # (k, C, 3), (k, C, 3, 3)
    v, delta2 = _design_shifts(mean, cov, r)  # (k, C, 2, 3), (k, C, 2)
    log_mass = log_ndtr(-np.sqrt(delta2))
    log_mass -= logsumexp(log_mass.reshape(k, -1), axis=1)[:, None, None]
    probs = np.exp(log_mass.reshape(k, -1))
    # one label per row: the defensive standard normal, or (pose, near / mirror)
    pick = (probs.cumsum(axis=1) < gen.random((k, 1))).sum(axis=1).clip(max=2 * nc - 1)
    nominal = gen.random(k) < DEFENSIVE
    u = gen.standard_normal((k, first.dim))
    u[:, first.angle_indices] = a
    rows = np.flatnonzero(~nominal)
    pose, side = np.divmod(pick[rows], 2)
    for c in np.unique(pose):
        sel = rows[pose == c]
        bt = gaussian_rows(states[comps[c]], a[sel])  # (m, 3, dim)
        u[sel] += np.einsum("mid,mi->md", bt, v[sel, c, side[pose == c]])
    errs = _all_errors(states, u)
    fail = np.einsum("kpi,kpi->kp", errs, errs) > r * r
    hit = fail.any(axis=1)
    proj = np.einsum("kcsi,kci->kcs", v, errs[:, comps] - mean)
    log_ratio = logsumexp((log_mass + proj - 0.5 * delta2).reshape(k, -1), axis=1)
    log_q = np.logaddexp(math.log(DEFENSIVE), math.log1p(-DEFENSIVE) + log_ratio)
    weights = np.exp(log_wa - log_q)
    return np.where(hit, weights, 0.0), weights, fail


def union_importance(
    states, n_samples: int, gen: np.random.Generator, *, n_pilot: int = 512
) -> UnionEstimate:
    """``P(max_t e_T(q_t) > e_max)`` for limit states sharing one clearance model.

    Args:
        states: One :class:`~pinclear.limit_state.ClearanceLimitState` per pose (common
            clearance model, ``e_max`` and component; checked by the caller).
        n_samples: Importance samples.
        gen: Generator.
        n_pilot: Pilot angle rows of the pose screening and of the angle proposal.
    """
    first = states[0]
    n = first.clearances.n_joints
    comps = _screen(states, gen, n_pilot)
    kept = [states[t] for t in comps]
    proposal = choose_proposal(
        lambda a: _union_log_spa(kept, a), n, n_pilot, "auto", gen, first.angle_periods
    )
    chunk = max(64, _ELEMENTS // (9 * len(comps) + 3 * len(states)))
    total = total2 = 0.0
    done = 0
    per, per2 = np.zeros(len(states)), np.zeros(len(states))
    parts = []  # (weights, packed failure patterns) of every chunk
    while done < n_samples:
        k = min(chunk, n_samples - done)
        if proposal.mixture is None:
            a, log_wa = gen.standard_normal((k, n)), np.zeros(k)
        else:
            a = proposal.mixture.sample(gen, k)
            log_wa = proposal.mixture.log_weight(a, stacked=True)
        terms, weights, fail = _chunk_terms(states, comps, a, log_wa, gen)
        total += float(terms.sum())
        total2 += float(terms @ terms)
        wf = weights[:, None] * fail
        per += wf.sum(axis=0)
        per2 += (wf * wf).sum(axis=0)
        parts.append((weights, np.packbits(fail, axis=1)))
        done += k
    mean = total / done
    var = max(total2 / done - mean * mean, 0.0) * done / max(done - 1, 1)
    p_t = per / done
    p_ind, se_ind = _independent(parts, p_t, len(states), done)
    return UnionEstimate(
        p_f=mean,
        std_error=math.sqrt(var / done),
        n_samples=done,
        angle_proposal=proposal.kind,
        n_hits=int(sum(np.count_nonzero(b.any(axis=1)) for _, b in parts)),
        per_pose_pf=p_t,
        per_pose_std_error=np.sqrt(np.maximum(per2 / done - p_t**2, 0.0) / max(done - 1, 1)),
        p_f_independent=p_ind,
        std_error_independent=se_ind,
        cv_terms=math.sqrt(var) / mean if mean > 0 else math.inf,
        n_component_poses=len(comps),
    )
