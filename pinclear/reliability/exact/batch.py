"""The exact method on many poses at once (GRI): shared angle points, batched tails.

For ``P`` poses of one arm with one clearance model, the conditional law of the error
given the angles is, at every pose, ``mean = m0_p + [c, s] @ Mcs_p`` and ``cov = C0_p
+ [c^2, s^2, c s] @ Ccs_p`` (``c, s = cos g, sin g`` of the clearance angles,
:meth:`~pinclear.limit_state.ClearanceLimitState.conditional_gaussian`): the angle
features are shared, only the coefficient matrices belong to a pose. So one set of
randomised Sobol' angle points (nominal density, ``R`` replicates) serves every pose;
the conditional moments of all poses are two matrix products, the saddle-point tails
one batched call, and the exact corrections of the control variate (``docs/exact_method.md``
section 3) one batched call at points shared by all poses. Each pose grows its own
prefix of the shared sequence until its relative standard error reaches
``target_cov``; each replicate's estimate ``A_r + B_r`` is unbiased at every pose,
whatever the accuracy of the saddle-point tail.

Poses where the nominal density is too uneven for that (rare ``p_f``: the projected
size exceeds ``max_samples``) are handed to the per-pose estimator with its importance
mixture (:func:`~pinclear.reliability.exact.conditional_exact`), and counted.

The GRI's own standard error comes from the replicates: on the shared points, replicate
``r`` gives an unbiased GRI ``sum_p w_p (A_rp + B_rp)``, and the spread of these ``R``
values holds every covariance between poses (the fallback poses are independent of
them and add their variances).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.special import ndtri

from ..._validate import fraction, integer, resolve_seed
from ...errors import ReliabilityError
from ..gchisq import log_ball_exceedance
from ..saddlepoint import log_spa_rows
from .batch_loaded import LoadedMoments, is_loaded
from .estimator import conditional_exact
from .moments import StackedMoments
from .rqmc import Uniforms, next_size

__all__ = ["BatchExactResult", "batch_conditional_exact"]

#: Poses per block of the batched products (memory: ~100 bytes per point and pose).
POSE_BLOCK = 64
#: First points per replicate, and replicates.
FIRST = 32
REPLICATES = 32


@dataclass(frozen=True)
class BatchExactResult:
    """Per-pose ``p_f`` of :func:`batch_conditional_exact` and the replicate estimates.

    Attributes:
        p_f: ``(P,)`` estimates.
        std_error: ``(P,)`` standard errors (spread of the replicates).
        n_samples: ``(P,)`` angle samples of each pose's estimate.
        replicates: ``(R, P)`` replicate estimates (NaN at fallback poses).
        fallback: Indices of the poses estimated one by one with the importance mixture.
        trusted: ``(P,)`` target reached (and, for fallbacks, the per-pose diagnostics).
        seconds: Wall time.
        details: Counts of tails and points.
    """

    p_f: np.ndarray
    std_error: np.ndarray
    n_samples: np.ndarray
    replicates: np.ndarray
    fallback: np.ndarray
    trusted: np.ndarray
    seconds: float
    details: dict = field(default_factory=dict)

    def weighted_mean(self, w: np.ndarray) -> tuple[float, float]:
        """``sum w p_f`` and its standard error (replicate spread on the shared points,
        plus the independent fallback poses' variances)."""
        shared = np.setdiff1d(np.arange(self.p_f.size), self.fallback)
        rep = self.replicates[:, shared] @ w[shared]
        var = float(rep.var(ddof=1)) / rep.size + float(
            np.sum((w[self.fallback] * self.std_error[self.fallback]) ** 2)
        )
        return float(w @ self.p_f), math.sqrt(var)


def _stacked_pieces(states) -> tuple[np.ndarray, ...]:
    """The poses' conditional pieces stacked for one product each.

    Raises:
        ReliabilityError: the poses do not share one clearance model.
    """
    ref = states[0].clearances
    for ls in states[1:]:
        c = ls.clearances
        if c.means.shape != ref.means.shape or not (
            np.array_equal(c.means, ref.means) and np.array_equal(c.cov, ref.cov)
        ):
            raise ReliabilityError("the batched exact method needs poses that share one clearance model")
    pieces = [ls._conditional_pieces for ls in states]
    mean0 = np.stack([p[0] for p in pieces])  # (P, 3)
    mcs = np.stack([p[1] for p in pieces], axis=1)  # (2n, P, 3)
    cov0 = np.stack([p[2].reshape(9) for p in pieces])  # (P, 9)
    ccs = np.stack([p[3] for p in pieces], axis=1)  # (3n, P, 9)
    return mean0, mcs.reshape(mcs.shape[0], -1), cov0, ccs.reshape(ccs.shape[0], -1)


class _Moments(StackedMoments):
    """Conditional means and covariances of a block of poses at shared angle points."""

    def __init__(self, states, clearances):
        self.clearances = clearances
        self.mean0, self.mcs, self.cov0, self.ccs = _stacked_pieces(states)
        self.n_poses = len(states)

    def features(self, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        g = self.clearances.angles(a)
        c, s = np.cos(g), np.sin(g)
        return np.concatenate([c, s], axis=1), np.concatenate([c * c, s * s, c * s], axis=1)


class _SharedRun:
    """The shared-point estimate of a block of poses (nominal RQMC + control variate)."""

    def __init__(self, states, R: int, gen: np.random.Generator, max_rows: int, rtol: float, moments=None):
        # loaded contact: the union of the poses' conditioning normals (.batch_loaded)
        self.moments = _Moments(states, states[0].clearances) if moments is None else moments
        self.n = int(np.asarray(states[0].angle_indices).size) if moments is None else moments.n_dims
        self.e_max = np.array([float(ls.e_max) for ls in states])
        self.R, self.rtol = R, rtol
        self.uniforms = Uniforms(
            self.n, 1, R, "sobol", np.random.default_rng(gen.integers(2**63)), max_rows=max_rows
        )
        self.pick_gen = np.random.default_rng(gen.integers(2**63))
        P = len(states)
        self.a = np.empty((R, 0, self.n))  # the shared points, (R, N, n)
        self.sum_spa = np.zeros((R, P))  # per replicate: sum of w p~ over the pose's prefix
        self.n_c = np.zeros(P, dtype=np.int64)
        self.sum_corr = np.zeros((R, P))  # sum of (p - p~) at the pose's picks
        self.n_e = np.zeros(P, dtype=np.int64)
        self.n_spa = self.n_exact = 0

    def _points(self, hi: int) -> None:
        have = self.a.shape[1]
        if hi > have:
            u = self.uniforms.rows([0], [have], [hi]).reshape(self.R, hi - have, self.n)
            self.a = np.concatenate([self.a, ndtri(np.clip(u, 1e-16, 1.0 - 1e-16))], axis=1)

    def _tails(self, a: np.ndarray, poses: np.ndarray, exact: bool) -> np.ndarray:
        """Tails ``(M, len(poses))`` (probabilities) at points ``a (M, n)``."""
        mean, cov = self.moments.at(self.moments.features(a), poses)
        r = np.tile(self.e_max[poses], a.shape[0])
        if exact:
            self.n_exact += r.size
            log_t = log_ball_exceedance(mean, cov, r, rtol=self.rtol)
        else:
            self.n_spa += r.size
            log_t = log_spa_rows(mean, cov, r)
        return np.exp(log_t).reshape(a.shape[0], poses.size)

    def grow(self, poses: np.ndarray, n_c: int) -> None:
        """Extend the prefix of ``poses`` (all at one size) to ``n_c`` points per replicate."""
        lo = int(self.n_c[poses[0]])
        self._points(n_c)
        pts = self.a[:, lo:n_c].reshape(-1, self.n)
        t = self._tails(pts, poses, exact=False).reshape(self.R, n_c - lo, poses.size)
        self.sum_spa[:, poses] += t.sum(axis=1)
        self.n_c[poses] = n_c

    def correct(self, poses: np.ndarray, n_e: int) -> None:
        """Exact corrections at ``n_e`` picks per replicate (among the first ``n_c`` points)."""
        lo = int(self.n_e[poses[0]])
        n_c = int(self.n_c[poses[0]])
        idx = np.floor(self.pick_gen.random((self.R, n_e - lo)) * n_c).astype(np.int64)
        pts = np.take_along_axis(self.a, idx[..., None], axis=1).reshape(-1, self.n)
        ex = self._tails(pts, poses, exact=True)
        spa = self._tails(pts, poses, exact=False)
        self.sum_corr[:, poses] += (ex - spa).reshape(self.R, n_e - lo, poses.size).sum(axis=1)
        self.n_e[poses] = n_e

    def replicates(self) -> np.ndarray:
        """``(R, P)`` replicate estimates ``A_r + B_r``."""
        return self.sum_spa / np.maximum(self.n_c, 1) + self.sum_corr / np.maximum(self.n_e, 1)


def _groups(keys: np.ndarray, poses: np.ndarray):
    """The poses split by equal ``keys`` (their current sizes)."""
    for k in np.unique(keys[poses]):
        yield poses[keys[poses] == k]


def _run_shared(
    run: _SharedRun, target_cov: float, max_per_rep: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Grow every pose to its target; returns ``(replicates, reached, hopeless)``."""
    P = run.e_max.size
    all_p = np.arange(P)
    run.grow(all_p, FIRST)
    run.correct(all_p, 1)
    reached = np.zeros(P, dtype=bool)
    hopeless = np.zeros(P, dtype=bool)
    while True:
        rep = run.replicates()
        p = rep.mean(axis=0)
        se = rep.std(axis=0, ddof=1) / math.sqrt(run.R)
        reached = (p > 0) & (se <= target_cov * p)
        # projected size at the current rate (variance ~ 1 / N): beyond the cap, hand over
        need = run.n_c * np.where(p > 0, (se / np.maximum(target_cov * p, 1e-300)) ** 2, np.inf)
        hopeless = ~reached & (need > 4 * max_per_rep)
        active = np.flatnonzero(~reached & ~hopeless)
        if active.size == 0:
            return rep, reached, hopeless
        var_a = rep.var(axis=0, ddof=1)  # split by term for the refinement choice
        a_rep = run.sum_spa / np.maximum(run.n_c, 1)
        b_rep = run.sum_corr / np.maximum(run.n_e, 1)
        gain_a = a_rep.var(axis=0, ddof=1) / run.n_c
        gain_b = b_rep.var(axis=0, ddof=1) / (run.n_e * 8.0)
        del var_a
        more_e = active[(gain_b[active] > gain_a[active]) & (run.n_e[active] < run.n_c[active])]
        more_c = np.setdiff1d(active, more_e)
        capped = more_c[np.array([next_size(int(m)) for m in run.n_c[more_c]], dtype=np.int64) > max_per_rep]
        if capped.size:
            hopeless[capped] = True
            more_c = np.setdiff1d(more_c, capped)
        if more_c.size == 0 and more_e.size == 0:
            return rep, reached, hopeless
        for g in _groups(run.n_c, more_c):
            run.grow(g, next_size(int(run.n_c[g[0]])))
        for g in _groups(run.n_e, more_e):
            run.correct(g, 2 * int(run.n_e[g[0]]))


def batch_conditional_exact(
    limit_states,
    *,
    target_cov: float = 0.02,
    max_samples: int = 65_536,
    seed: int | None = 0,
    n_replicates: int = REPLICATES,
    rtol: float = 1e-4,
    fallback_options: dict | None = None,
) -> BatchExactResult:
    """``p_f`` of the exact method at many poses on shared angle points.

    Args:
        limit_states: :class:`~pinclear.limit_state.ClearanceLimitState` objects of one
            clearance model (any poses, any ``e_max``).
        target_cov: Relative standard error wanted at every pose.
        max_samples: Shared angle samples per pose at most; poses that would need more
            (rare ``p_f`` under the nominal density) are estimated one by one by
            :func:`~pinclear.reliability.exact.conditional_exact` (importance mixture).
        seed: Seed of the shared points (and of the fallbacks).
        n_replicates: Independent scrambles of the shared points.
        rtol: Relative accuracy of the exact tails.
        fallback_options: Extra options of the per-pose fallback.

    Returns:
        A :class:`BatchExactResult`.

    Raises:
        ReliabilityError: the poses do not share one clearance model.
        InvalidParameterError: an option out of range.
    """
    start = time.perf_counter()
    states = list(limit_states)
    fraction("target_cov", target_cov)
    integer("max_samples", max_samples, minimum=FIRST * n_replicates)
    integer("n_replicates", n_replicates, minimum=2)
    gen, seed_used = resolve_seed(seed, None)
    max_per_rep = max_samples // n_replicates
    P = len(states)
    rep = np.empty((n_replicates, P))
    n_used = np.zeros(P, dtype=np.int64)
    reached = np.zeros(P, dtype=bool)
    counts = {"n_spa_tails": 0, "n_exact_tails": 0}
    block_seed = int(gen.integers(2**63))
    loaded = is_loaded(states)
    if loaded and not all(ls.clearances.contact is not None for ls in states):
        raise ReliabilityError("the batched exact method needs poses of one contact model (random or loaded)")
    for lo in range(0, P, POSE_BLOCK):
        block = states[lo : lo + POSE_BLOCK]
        moments = LoadedMoments(block) if loaded else None
        if moments is not None and moments.n_dims == 0:  # every direction fixed: one tail per pose
            e = np.array([float(ls.e_max) for ls in block])
            rep[:, lo : lo + len(block)] = np.exp(
                log_ball_exceedance(moments.mean0, moments.cov0.reshape(-1, 3, 3), e, rtol=rtol)
            )
            n_used[lo : lo + len(block)] = 1
            reached[lo : lo + len(block)] = True
            counts["n_exact_tails"] += len(block)
            continue
        # every block on the same points: common random numbers across the whole batch
        run = _SharedRun(
            block, n_replicates, np.random.default_rng(block_seed), max_per_rep + 1, rtol, moments
        )
        r_b, ok, _ = _run_shared(run, target_cov, max_per_rep)
        rep[:, lo : lo + len(block)] = r_b
        n_used[lo : lo + len(block)] = run.n_c * n_replicates
        reached[lo : lo + len(block)] = ok
        counts["n_spa_tails"] += run.n_spa
        counts["n_exact_tails"] += run.n_exact
    p = rep.mean(axis=0)
    se = rep.std(axis=0, ddof=1) / math.sqrt(n_replicates)
    fallback = np.flatnonzero(~reached)
    opts = {"target_cov": target_cov, "seed": seed_used, "rtol": rtol, **(fallback_options or {})}
    for i in fallback:
        res = conditional_exact(states[i], **opts)
        p[i], se[i], n_used[i], reached[i] = res.p_f, res.std_error, res.n_samples, res.diagnostics.trusted
        rep[:, i] = np.nan
        counts["n_spa_tails"] += res.diagnostics.details["n_spa_tails"]
        counts["n_exact_tails"] += res.diagnostics.details["n_exact_tails"]
    return BatchExactResult(
        p_f=p,
        std_error=se,
        n_samples=n_used,
        replicates=rep,
        fallback=fallback,
        trusted=reached,
        seconds=time.perf_counter() - start,
        details={**counts, "n_fallback": int(fallback.size), "n_replicates": n_replicates, "seed": seed_used},
    )
