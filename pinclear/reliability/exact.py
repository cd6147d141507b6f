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

Estimator. The ``a`` are drawn by randomised quasi-Monte Carlo (``R`` independent
Owen-scrambled Sobol' sequences; the standard error comes from the spread of the
``R`` replicate means, so it is honest whatever the integrand's smoothness) or by
plain Monte Carlo (``sampler="random"``, standard error from the sample variance).
For rare events ``p(a)`` concentrates where the angles line up the clearance
errors, so the angles are importance-sampled from the defensive mixture::

    q(a) = alpha_0 phi(a) + sum_k alpha_k N(a; m_k, 1.2^2 H_k^-1),

where ``m_k`` are the local maxima of ``log phi(a) + log p(a)`` (found by damped
Newton from the best pilot points; there are typically several, related by the
symmetries of the arm), ``H_k`` the negative Hessians there, ``alpha_k`` their
Laplace masses and ``alpha_0 = 0.1``. The weight ``phi / q <= 1 / alpha_0`` is
bounded, so the estimator ``mean(phi(a) p(a) / q(a))`` is unbiased with finite
variance whatever the modes found. ``importance="auto"`` uses the mixture when the
nominal pilot's per-sample coefficient of variation is large and the mixture
pilot's is smaller.
"""

from __future__ import annotations

import math
import time
import warnings

import numpy as np
from scipy.special import ndtri
from scipy.stats import norm, qmc

from ..errors import InvalidParameterError, ReliabilityError
from .gchisq import log_ball_exceedance
from .mc import resolve_seed
from .result import Diagnostics, ReliabilityResult

__all__ = ["conditional_exact", "conditional_log_pf"]

#: Rows per call of the tail routine (memory bound).
CHUNK = 8192
#: Weight of the nominal density in the importance mixture (bounds phi / q by 10).
DEFENSIVE = 0.1
#: Inflation of the Laplace covariances of the mixture components.
INFLATE = 1.2
#: ``importance="auto"`` builds the mixture when the nominal pilot's per-sample
#: coefficient of variation exceeds this, and keeps it when it lowers that by more
#: than ``AUTO_GAIN`` (the nominal Sobol' points gain more from QMC than the mixture).
AUTO_CV = 2.0
AUTO_GAIN = 3.0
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
        self.cum = np.cumsum(self.weights)
        self.cum[-1] = 1.0
        inv = np.linalg.inv(self.chols)
        self.inv_chols = inv
        self.log_dets = 2.0 * np.sum(np.log(np.diagonal(self.chols, axis1=1, axis2=2)), axis=1)

    @property
    def n_components(self) -> int:
        return self.weights.size

    def from_uniform(self, uni: np.ndarray) -> np.ndarray:
        """Points from uniforms ``(N, n + 1)``: first column picks the component."""
        comp = np.searchsorted(self.cum, uni[:, 0], side="right")
        comp = np.minimum(comp, self.n_components - 1)
        z = ndtri(np.clip(uni[:, 1:], 1e-16, 1.0 - 1e-16))
        out = z.copy()
        for k in range(1, self.n_components):
            sel = comp == k
            if np.any(sel):
                out[sel] = self.means[k - 1] + z[sel] @ self.chols[k - 1].T
        return out

    def log_density(self, a: np.ndarray) -> np.ndarray:
        n = a.shape[1]
        terms = [math.log(self.weights[0]) + _log_phi(a)]
        for k in range(1, self.n_components):
            y = (a - self.means[k - 1]) @ self.inv_chols[k - 1].T
            terms.append(math.log(self.weights[k]) - 0.5 * np.einsum("ij,ij->i", y, y)
                         - 0.5 * n * _LOG_2PI - 0.5 * self.log_dets[k - 1])
        return np.logaddexp.reduce(np.stack(terms), axis=0)


def _fd_newton(ls, starts, rtol, counter, iters=6, step=5e-2):
    """Local maxima of ``h(a) = log phi(a) + log p(a)`` from ``starts (M, n)``.

    Damped Newton with central finite-difference gradients and Hessians, all starts
    evaluated in one batch per iteration. Returns ``(modes, h, neg_hessians)``.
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
        vals = conditional_log_pf(ls, pts, rtol=rtol) + _log_phi(pts)
        counter[0] += pts.shape[0]
        vals = np.maximum(vals.reshape(m, -1), -1e300)  # log p = -inf: keep finite
        h0 = vals[:, 0]
        grad = np.empty((m, n))
        hess = np.empty((m, n, n))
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
    for _ in range(iters):
        # Newton on -h with a Levenberg shift that makes the model convex
        neg = -hess
        lam_min = np.linalg.eigvalsh(neg)[:, 0]
        shift = np.where(lam_min < 0.1, 0.1 - lam_min, 0.0)
        delta = np.linalg.solve(neg + shift[:, None, None] * np.eye(n), grad[..., None])[..., 0]
        norms = np.linalg.norm(delta, axis=1)
        delta *= np.minimum(1.0, 1.5 / np.maximum(norms, 1e-300))[:, None]
        h_t, g_t, hs_t = stencil(a + delta)
        better = h_t >= h0 - 1e-12
        a = np.where(better[:, None], a + delta, a)
        h0 = np.where(better, h_t, h0)
        grad = np.where(better[:, None], g_t, grad)
        hess = np.where(better[:, None, None], hs_t, hess)
        if np.all(np.linalg.norm(grad, axis=1) < 1e-4) or np.all(norms < 1e-6):
            break
    return a, h0, -hess


def _build_mixture(ls, pilot_a, pilot_h, rtol, counter, n_starts=6):
    """Modes of ``h`` from the best distinct pilot points, and the defensive mixture."""
    order = np.argsort(-pilot_h)
    starts = []
    for i in order:
        if all(np.linalg.norm(pilot_a[i] - s) > 1.0 for s in starts):
            starts.append(pilot_a[i])
        if len(starts) >= n_starts:
            break
    modes, hvals, neg_h = _fd_newton(ls, np.array(starts), rtol, counter)
    # distinct modes; Laplace masses; covariances (inflated, positive definite)
    n = modes.shape[1]
    keep_modes, keep_covs, keep_logmass, keep_h = [], [], [], []
    for idx in np.argsort(-hvals):
        if any(np.linalg.norm(modes[idx] - k) < 0.25 for k in keep_modes):
            continue
        w, v = np.linalg.eigh(0.5 * (neg_h[idx] + neg_h[idx].T))
        w = np.clip(w, 0.25, None)  # curvature floor: variance at most 4 per direction
        cov = (v / w) @ v.T * INFLATE**2
        keep_modes.append(modes[idx])
        keep_covs.append(cov)
        keep_h.append(hvals[idx])
        keep_logmass.append(hvals[idx] + 0.5 * (n * _LOG_2PI - np.sum(np.log(w))))
    logmass = np.array(keep_logmass)
    sel = logmass >= logmass.max() - math.log(1e3)
    logmass = logmass[sel]
    mass = np.exp(logmass - logmass.max())
    comp_w = (1.0 - DEFENSIVE) * mass / mass.sum()
    mixture = _Mixture(np.array(keep_modes)[sel], np.array(keep_covs)[sel],
                       np.concatenate([[DEFENSIVE], comp_w]))
    info = {"modes": np.array(keep_modes)[sel], "log_h_at_modes": np.array(keep_h)[sel],
            "component_weights": mixture.weights}
    return mixture, info


# -- sampling --------------------------------------------------------------------------
class _Stream:
    """Uniform points for one replicate: scrambled Sobol' or pseudo-random."""

    def __init__(self, dim, sampler, gen):
        self.sampler = sampler
        self.gen = gen
        self.dim = dim
        if sampler == "sobol":
            self.sobol = qmc.Sobol(dim, scramble=True, seed=gen)

    def draw(self, k):
        if self.sampler == "sobol":
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # balance warning
                return self.sobol.random(k)
        return self.gen.random((k, self.dim))


def _log_terms(ls, uni, mixture, n, rtol):
    """``log(phi(a) p(a) / q(a))`` and ``log(phi / q)`` for uniforms ``uni``."""
    if mixture is None:
        a = ndtri(np.clip(uni[:, 1:], 1e-16, 1.0 - 1e-16))
        log_w = np.zeros(a.shape[0])
    else:
        a = mixture.from_uniform(uni)
        log_w = _log_phi(a) - mixture.log_density(a)
    return log_w + conditional_log_pf(ls, a, rtol=rtol), log_w


def _replicate_estimate(log_terms_per_rep):
    """Mean of each replicate from its log terms, with a common shift."""
    shift = max(float(np.max(t)) for t in log_terms_per_rep)
    means = np.array([np.mean(np.exp(t - shift)) for t in log_terms_per_rep])
    return means, shift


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
    n_replicates: int = 16,
    n_pilot: int = 1024,
    rtol: float = 1e-4,
    clearance=None,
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
            of ``n_replicates``); overrides ``target_cov``.
        max_angles: Cap on angle samples (pilots excluded).
        seed: Seed of the generator (ignored when ``rng`` is given).
        rng: Explicit generator.
        importance: ``"auto"`` (importance sampling when it lowers the variance),
            ``"on"`` or ``"off"``.
        sampler: ``"sobol"`` (randomised QMC, ``n_replicates`` scrambles) or
            ``"random"`` (plain Monte Carlo over the angles).
        n_replicates: Independent scrambles (standard error from their spread).
        n_pilot: Angle samples of each pilot (nominal, and mixture if built).
        rtol: Relative accuracy of each conditional tail (default 1e-4: a bias 100x
            below a 1% statistical error; the tails reach 1e-14 when asked).
        clearance: The clearance spec, recorded in the result.

    Returns:
        A :class:`ReliabilityResult` with ``method="exact"``; ``n_samples`` counts the
        angle samples of the final estimate, ``n_evaluations`` every conditional
        tail evaluated (pilots and mode search included).

    Raises:
        ReliabilityError: the limit state has no conditional-Gaussian structure.
        InvalidParameterError: an option out of range.
    """
    n = _check_structure(limit_state)
    importance = _check_options(target_cov, n_angles, max_angles, importance, sampler,
                                n_replicates, rtol)
    if isinstance(n_pilot, bool) or not isinstance(n_pilot, (int, np.integer)) or n_pilot < 16:
        raise InvalidParameterError(f"n_pilot={n_pilot!r} must be an integer >= 16")
    gen, seed_used = resolve_seed(seed, rng)
    start_time = time.perf_counter()
    counter = [0]
    warn: list[str] = []

    # nominal pilot (plain pseudo-random points: only used to decide and to start)
    pilot_a = gen.standard_normal((n_pilot, n))
    pilot_log_p = conditional_log_pf(limit_state, pilot_a, rtol=rtol)
    counter[0] += n_pilot
    shift = pilot_log_p.max()
    pp = np.exp(pilot_log_p - shift)
    cv_nominal = float(np.std(pp) / np.mean(pp))
    mixture = None
    proposal = "nominal"
    mix_info: dict = {}
    cv_mixture = None
    if importance == "on" or (importance == "auto" and cv_nominal > AUTO_CV):
        try:
            mixture, mix_info = _build_mixture(limit_state, pilot_a,
                                               pilot_log_p + _log_phi(pilot_a),
                                               min(rtol, 1e-6), counter)
        except np.linalg.LinAlgError as exc:  # pragma: no cover - defensive
            warn.append(f"importance mixture could not be built ({exc}); sampled nominally")
            mixture = None
        if mixture is not None:
            uni = gen.random((n_pilot, n + 1))
            t, _ = _log_terms(limit_state, uni, mixture, n, rtol)
            counter[0] += n_pilot
            tt = np.exp(t - t.max())
            cv_mixture = float(np.std(tt) / np.mean(tt))
            if importance == "auto" and AUTO_GAIN * cv_mixture >= cv_nominal:
                mixture = None
            else:
                proposal = "mixture"

    # main estimate: R replicates, doubling their length until the target is met
    streams = [_Stream(n + 1, sampler, np.random.default_rng(gen.integers(2**63)))
               for _ in range(n_replicates)]
    terms: list[list[np.ndarray]] = [[] for _ in range(n_replicates)]
    weights: list[list[np.ndarray]] = [[] for _ in range(n_replicates)]
    if n_angles is not None:
        per_rep = [int(math.ceil(n_angles / n_replicates))]
    else:
        first = 64
        per_rep = [first]
        while first * 2 * n_replicates <= max_angles:
            first *= 2
            per_rep.append(first)
    done_per_rep = 0
    reached = n_angles is not None
    p_f = se = 0.0
    for total in per_rep:
        k = total - done_per_rep
        uni = np.concatenate([stream.draw(k) for stream in streams])
        t_all, w_all = _log_terms(limit_state, uni, mixture, n, rtol)
        for r in range(n_replicates):
            terms[r].append(t_all[r * k : (r + 1) * k])
            weights[r].append(w_all[r * k : (r + 1) * k])
        counter[0] += k * n_replicates
        done_per_rep = total
        flat = [np.concatenate(x) for x in terms]
        if sampler == "sobol":
            means, sh = _replicate_estimate(flat)
            p_scaled = float(np.mean(means))
            se_scaled = float(np.std(means, ddof=1) / math.sqrt(n_replicates))
        else:
            allt = np.concatenate(flat)
            sh = float(allt.max())
            vals = np.exp(allt - sh)
            p_scaled = float(vals.mean())
            se_scaled = float(vals.std(ddof=1) / math.sqrt(vals.size))
        p_f = p_scaled * math.exp(sh)
        se = se_scaled * math.exp(sh)
        if n_angles is None and p_f > 0.0 and se <= target_cov * p_f:
            reached = True
            break
    n_used = done_per_rep * n_replicates
    if not reached:
        warn.append(f"target relative standard error {target_cov} not reached with "
                    f"{n_used} angle samples (got {se / p_f if p_f > 0 else float('inf'):.3g}); "
                    "raise max_angles")

    allt = np.concatenate([np.concatenate(x) for x in terms])
    allw = np.concatenate([np.concatenate(x) for x in weights])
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
    }
    if mix_info:
        details["angle_modes"] = mix_info["modes"]
        details["log_h_at_modes"] = mix_info["log_h_at_modes"]
        details["component_weights"] = mix_info["component_weights"]
    return ReliabilityResult(
        method="exact", p_f=float(p_f), std_error=float(se), ci95=ci, n_samples=int(n_used),
        n_evaluations=int(counter[0]), seconds=seconds, seed=seed_used,
        e_max=float(limit_state.e_max), component=getattr(limit_state, "component", "translation"),
        beta=float(-norm.ppf(p_f)) if 0.0 < p_f < 1.0 else None,
        diagnostics=Diagnostics(trusted=reached and ess_terms >= 50, warnings=tuple(warn),
                                details=details),
        clearance=clearance,
        extras={"target_cov": target_cov, "proposal": proposal, "ess": ess_terms},
    )
