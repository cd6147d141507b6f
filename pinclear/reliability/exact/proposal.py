"""The exact method's proposal over the angles: pilots, mode search, symmetry images, the mixture.

Everything here shapes the proposal only and uses the saddle-point tail ``log_p``
(a callable on angle rows); a poor proposal costs variance, never accuracy. See
``docs/exact_method.md`` section 3.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..mixture import DefensiveMixture, log_phi

__all__ = ["Proposal", "build_mixture", "choose_proposal", "fd_newton", "mixture_pilot", "symmetry_images"]

#: Weight of the nominal density in the importance mixture (bounds phi / q by 10).
DEFENSIVE = 0.1
#: Inflation of the Laplace covariances of the mixture components.
INFLATE = 1.15
#: ``importance="auto"`` builds the mixture when the nominal pilot's per-sample
#: coefficient of variation exceeds this, and keeps it when it lowers that by more
#: than ``AUTO_GAIN`` (the nominal Sobol' points gain more from QMC than the mixture).
AUTO_CV = 2.0
AUTO_GAIN = 3.0
#: Scale of the wide pilot that adds mode-search starts far from the origin.
WIDE = 2.0
#: A mixture-pilot point whose term exceeds the pilot estimate this many times starts
#: a second mode search.
MISSED_RATIO = 8.0
#: A mixture pilot with a per-sample coefficient of variation above ``WIDEN_CV`` is
#: retried with every component ``WIDEN`` times wider (kept if more even).
WIDEN_CV = 1.0
WIDEN = 1.6
#: ``(weight, scale)`` of the centred wide component ``N(0, scale^2 I)`` (``wide="auto"``
#: below; limit states with a ``proposal_wide`` attribute choose their own):
#: at the 5R pose near type II its conditional tail has a broad ridge of mass in the
#: angles near ``u_j = +-P_j / 2`` that no Laplace component covers; with this
#: component the largest term of ``phi p / q`` fell from 122 to 33 times the mean.
WIDE_COMPONENT = (0.1, 1.6)
#: ``wide="auto"`` (the exact method's default) adds ``WIDE_COMPONENT`` where the
#: nominal pilot's p_f estimate is at least ``WIDE_ABOVE``: there the failure mass in
#: the angles can be broad (the 5R near type II: the reported error 3x too small
#: without it); at rarer levels it sits near the modes and the component only costs.
WIDE_ABOVE = 1e-4
#: Share of the proportional allocation in the blend with Neyman's (see mixture_pilot).
ALLOC_MIX = 0.25
_LOG_2PI = math.log(2.0 * math.pi)


@dataclass(frozen=True)
class Proposal:
    """The angle proposal chosen by the pilots.

    ``mixture`` is None for the nominal density; ``allocation`` is the share of the
    samples of each mixture component (``(1,)`` for the nominal); ``info`` holds the
    modes and weights of the mixture built (also when ``importance="auto"`` rejected it).
    """

    mixture: DefensiveMixture | None
    allocation: np.ndarray
    cv_nominal: float
    cv_mixture: float | None = None
    info: dict = field(default_factory=dict)
    warnings: tuple[str, ...] = ()

    @property
    def kind(self) -> str:
        return "nominal" if self.mixture is None else "mixture"

    @property
    def weights(self) -> np.ndarray:
        """Weights ``alpha_k`` of the strata (the nominal alone: ``(1,)``)."""
        return np.array([1.0]) if self.mixture is None else self.mixture.weights


def choose_proposal(
    log_p, n: int, n_pilot: int, importance: str, gen: np.random.Generator, periods, wide=None
) -> Proposal:
    """Nominal pilot, and where it is uneven (or ``importance="on"``) the mixture.

    The mode search starts from the nominal pilot and a wider one (``WIDE`` x the
    standard deviation), which reaches the small, distant modes the nominal misses.
    ``wide``: ``(weight, scale)`` of a centred ``N(0, scale^2 I)`` component added to
    the mixture (None: none, the default; see :data:`WIDE_COMPONENT`); ``"auto"``:
    :data:`WIDE_COMPONENT` if the nominal pilot's p_f is at least :data:`WIDE_ABOVE`.
    """
    pilot_a = gen.standard_normal((n_pilot, n))
    pilot_log_p = log_p(pilot_a)
    shift = pilot_log_p.max()
    if not np.isfinite(shift):  # no pilot angle has a failure probability (a degenerate law)
        return Proposal(None, np.array([1.0]), 0.0)
    pp = np.exp(pilot_log_p - shift)
    nominal = Proposal(None, np.array([1.0]), float(np.std(pp) / np.mean(pp)))
    if isinstance(wide, str):  # "auto"
        wide = WIDE_COMPONENT if shift + math.log(np.mean(pp)) >= math.log(WIDE_ABOVE) else None
    if not (importance == "on" or (importance == "auto" and nominal.cv_nominal > AUTO_CV)):
        return nominal
    wide_a = WIDE * gen.standard_normal((max(16, n_pilot // 2), n))
    wide_h = log_p(wide_a) + log_phi(wide_a)
    try:
        mixture, info, found = build_mixture(
            log_p,
            np.concatenate([pilot_a, wide_a]),
            np.concatenate([pilot_log_p + log_phi(pilot_a), wide_h]),
            periods=periods,
            wide=wide,
        )
    except np.linalg.LinAlgError as exc:  # pragma: no cover - defensive
        return replace(
            nominal, warnings=(f"importance mixture could not be built ({exc}); sampled nominally",)
        )
    mixture, alloc, cv_mixture, info = _checked_mixture(
        log_p, mixture, info, found, max(16, n_pilot // 2), gen, periods, wide
    )
    if importance == "auto" and AUTO_GAIN * cv_mixture >= nominal.cv_nominal:
        return replace(nominal, cv_mixture=cv_mixture, info=info)
    return replace(nominal, mixture=mixture, allocation=alloc, cv_mixture=cv_mixture, info=info)


def _checked_mixture(log_p, mixture, info, found, n_mix, gen, periods, wide=None):
    """The mixture pilot, stratified like the final estimate, and the two guards.

    Pilot points far above the estimate sit where the mixture misses mass (a mode the
    search did not reach): search again from them, once. A pilot this uneven
    (``WIDEN_CV``) means Laplace components narrower than ``phi p`` (a curved ridge,
    say): try them wider and keep the more even one. Returns ``(mixture, allocation,
    cv_mixture, info)``.
    """
    alloc, cv_mixture, mix_a, log_ratio = mixture_pilot(mixture, log_p, n_mix, gen)
    far = np.min(np.sum((mix_a[:, None, :] - found[0][None]) ** 2, axis=-1), axis=1)
    missed = (log_ratio > math.log(MISSED_RATIO)) & (far > 0.25)
    if np.any(missed):
        try:
            mixture, info, found = build_mixture(
                log_p, mix_a[missed], log_ratio[missed], n_starts=6, found=found, periods=periods, wide=wide
            )
            alloc, cv_mixture, _, _ = mixture_pilot(mixture, log_p, n_mix, gen)
            info["second_search"] = True
        except np.linalg.LinAlgError:  # pragma: no cover - defensive
            pass
    if cv_mixture > WIDEN_CV:
        wider = mixture.widened(WIDEN)
        alloc_w, cv_w, _, _ = mixture_pilot(wider, log_p, n_mix, gen)
        if cv_w < cv_mixture:
            mixture, alloc, cv_mixture = wider, alloc_w, cv_w
            info["widened"] = WIDEN
    return mixture, alloc, cv_mixture, info


def distinct(points, values, radius=0.25):
    """Indices of the points kept greedily by value: the best, then the best farther
    than ``radius`` from every kept one."""
    order = np.argsort(-values)
    close = np.sum((points[order, None, :] - points[None, order, :]) ** 2, axis=-1) < radius**2
    taken = np.zeros(order.size, dtype=bool)
    for i in range(order.size):
        taken[i] = not np.any(close[i] & taken)
    return order[taken]


def symmetry_images(log_p, modes, hvals, neg_h, periods):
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
    cand, cand_h = _mirror_images(m, nh)
    dirs = np.array([], dtype=int) if periods is None else np.flatnonzero(np.isfinite(periods))
    if dirs.size:
        per_c, per_h = _periodic_images(m, nh, hvals[idx], periods, dirs, floor)
        cand, cand_h = np.concatenate([cand, per_c]), np.concatenate([cand_h, per_h])
    new = np.min(np.sum((cand[:, None, :] - modes[None]) ** 2, axis=-1), axis=1) > 1.0
    cand, cand_h = cand[new], cand_h[new]
    if cand.shape[0] == 0:
        return modes, hvals, neg_h
    h_c = log_p(cand) + log_phi(cand)
    keep = h_c > floor
    return (
        np.concatenate([modes, cand[keep]]),
        np.concatenate([hvals, h_c[keep]]),
        np.concatenate([neg_h, cand_h[keep]]),
    )


def _mirror_images(m, nh):
    """``u_j -> -u_j`` of every mode ``m (M, n)``, with the mirrored Hessians ``nh``."""
    n = m.shape[1]
    mirror = 1.0 - 2.0 * np.eye(n)  # row j flips u_j
    cand = (m[:, None, :] * mirror[None]).reshape(-1, n)
    cand_h = (nh[:, None] * mirror[None, :, :, None] * mirror[None, :, None, :]).reshape(-1, n, n)
    return cand, cand_h


def _periodic_images(m, nh, hv, periods, dirs, floor):
    """Predicted modes near ``m +- P_j e_j`` for the periodic directions ``dirs``."""
    w, v = np.linalg.eigh(0.5 * (nh + np.swapaxes(nh, -1, -2)))
    inv = (v / np.clip(w, 0.25, None)[:, None, :]) @ np.swapaxes(v, -1, -2)  # H^-1
    per = periods[dirs]  # (J,)
    sign = np.array([1.0, -1.0])
    # image a = m + k P_j e_j, gradient m - a = -k P_j e_j, step H^-1 (m - a)
    step = -(
        sign[None, None, :, None]
        * per[None, :, None, None]
        * np.swapaxes(inv[:, :, dirs], 1, 2)[:, :, None, :]
    )  # (M, J, 2, n)
    h_a = (
        hv[:, None, None]
        - 0.5
        * (2.0 * sign[None, None, :] * per[None, :, None] * m[:, dirs][:, :, None] + per[None, :, None] ** 2)
        + 0.5 * per[None, :, None] ** 2 * inv[:, dirs, dirs][:, :, None]
    )
    ok = (np.linalg.norm(step, axis=-1) < 1.5) & (h_a > floor)
    shift = np.zeros(step.shape)
    shift[:, np.arange(dirs.size), :, dirs] = sign[None, None, :] * per[:, None, None]
    return (
        (m[:, None, None, :] + shift + step)[ok],
        nh[np.broadcast_to(np.arange(m.shape[0])[:, None, None], ok.shape)[ok]],
    )


#: From this many angles on, the Newton iterations of the mode search use one-sided
#: cross terms (``1 + 2n + n(n-1)/2`` points per start: 36 instead of 99 for 7 angles);
#: the Hessians that shape the proposal are always recomputed with the central stencil.
CHEAP_STENCIL_FROM = 7
#: Newton iterations of the mode search, with the central and with the cheap stencil.
#: With 3 on Panda every one of the 24 starts was still far from its mode (gradient
#: norm 1-12): ~70 components sat at non-modes and their images. With 5 it keeps ~17
#: (the main points' cost falls with the number of components); on the 3R and UR5, 5
#: iterations raised the spread of ``z`` to 1.2-1.5 on the robustness bed (converged
#: modes, narrower coverage), so they keep 3.
NEWTON_ITERS = {False: 3, True: 5}


def _stencil(log_p, x, step, cheap=False):
    """``h = log phi + log_p`` at the rows of ``x`` with central finite-difference
    gradients and Hessians (all points in one batch): ``(h, grad, hess)``. ``cheap``:
    cross terms ``(f(x+ei+ej) - f(x+ei) - f(x+ej) + f(x)) / step^2`` (first order)."""
    n = x.shape[1]
    eye = np.eye(n) * step
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    pts = [x]
    for i in range(n):
        pts += [x + eye[i], x - eye[i]]
    for i, j in pairs:
        if cheap:
            pts.append(x + eye[i] + eye[j])
        else:
            pts += [x + eye[i] + eye[j], x - eye[i] - eye[j], x + eye[i] - eye[j], x - eye[i] + eye[j]]
    pts = np.stack(pts, axis=1).reshape(-1, n)
    vals = log_p(pts) + log_phi(pts)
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
        if cheap:
            f = vals[:, base + p]
            hij = (f - vals[:, 1 + 2 * i] - vals[:, 1 + 2 * j] + h0) / step**2
        else:
            f = vals[:, base + 4 * p : base + 4 * p + 4]
            hij = (f[:, 0] + f[:, 1] - f[:, 2] - f[:, 3]) / (4 * step**2)
        hess[:, i, j] = hess[:, j, i] = hij
    return h0, grad, hess


def fd_newton(log_p, starts, iters=None, step=5e-2):
    """Local maxima of ``h(a) = log phi(a) + log_p(a)`` from ``starts (M, n)``.

    ``log_p`` is the (saddle-point) conditional log tail. Damped Newton with central
    finite-difference gradients and Hessians, all starts evaluated in one batch per
    iteration; ``iters`` (default ``NEWTON_ITERS``). Returns ``(modes, h, neg_hessians)``.
    """
    a = np.array(starts, dtype=float)
    m, n = a.shape
    cheap = n >= CHEAP_STENCIL_FROM
    iters = NEWTON_ITERS[cheap] if iters is None else iters
    h0, grad, hess = _stencil(log_p, a, step, cheap)
    active = np.ones(m, dtype=bool)
    for _ in range(iters):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        # Newton on -h with a Levenberg shift that makes the model convex
        neg = -hess[idx]
        lam_min = np.linalg.eigvalsh(neg)[:, 0]
        shift = np.where(lam_min < 0.1, 0.1 - lam_min, 0.0)
        delta = np.linalg.solve(neg + shift[:, None, None] * np.eye(n), grad[idx][..., None])[..., 0]
        norms = np.linalg.norm(delta, axis=1)
        delta *= np.minimum(1.0, 1.5 / np.maximum(norms, 1e-300))[:, None]
        h_t, g_t, hs_t = _stencil(log_p, a[idx] + delta, step, cheap)
        better = h_t >= h0[idx] - 1e-12
        a[idx] = np.where(better[:, None], a[idx] + delta, a[idx])
        h0[idx] = np.where(better, h_t, h0[idx])
        grad[idx] = np.where(better[:, None], g_t, grad[idx])
        hess[idx] = np.where(better[:, None, None], hs_t, hess[idx])
        # converged starts, and starts that joined a better one, stop iterating
        done = (np.linalg.norm(grad[idx], axis=1) < 1e-3) | (norms < 1e-4)
        close = np.sum((a[idx, None, :] - a[None, :, :]) ** 2, axis=-1) < 0.01
        ahead = (h0[None, :] > h0[idx, None]) | (
            (h0[None, :] == h0[idx, None]) & (np.arange(m)[None, :] < idx[:, None])
        )
        active[idx[done | np.any(close & ahead, axis=1)]] = False
    if cheap:  # central Hessians at the distinct modes (the others are dropped later)
        kept = distinct(a, h0)
        h0[kept], _, hess[kept] = _stencil(log_p, a[kept], step)
    return a, h0, -hess


def _search_starts(pilot_a, pilot_h, n_starts):
    """Up to ``n_starts`` pilot points, greedily: the best, then the best farther than 1."""
    top = pilot_a[np.argsort(-pilot_h)]
    alive = np.ones(top.shape[0], dtype=bool)
    starts = []
    while np.any(alive) and len(starts) < n_starts:
        i = int(np.argmax(alive))
        starts.append(top[i])
        alive &= np.sum((top - top[i]) ** 2, axis=1) > 1.0
    return np.array(starts)


def build_mixture(log_p, pilot_a, pilot_h, n_starts=24, found=None, periods=None, wide=None):
    """Modes of ``h`` from the best distinct pilot points, and the defensive mixture.

    ``found``: modes of an earlier round ``(modes, h, neg_hessians)``, merged in.
    ``periods``: period of ``p`` in each angle coordinate (``inf`` or ``None``: none),
    for the modes' symmetry images (:func:`symmetry_images`). ``wide``: see
    :func:`choose_proposal`.
    Returns ``(mixture, info, found)`` with the distinct modes found so far.
    """
    modes, hvals, neg_h = fd_newton(log_p, _search_starts(pilot_a, pilot_h, n_starts))
    if found is not None:
        modes, hvals, neg_h = (
            np.concatenate([f, x]) for f, x in zip(found, (modes, hvals, neg_h), strict=True)
        )
    kept = distinct(modes, hvals)
    modes, hvals, neg_h = modes[kept], hvals[kept], neg_h[kept]
    modes, hvals, neg_h = symmetry_images(log_p, modes, hvals, neg_h, periods)
    mixture, kept = _laplace_mixture(modes, hvals, neg_h, wide)
    info = {"modes": modes[kept], "log_h_at_modes": hvals[kept], "component_weights": mixture.weights}
    return mixture, info, (modes, hvals, neg_h)


def _laplace_mixture(modes, hvals, neg_h, wide=None):
    """The defensive mixture of the Laplace approximations at the distinct modes holding
    at least 1e-3 of the largest mass (and the ``wide`` component, last, if any);
    returns it and the indices of the modes used."""
    n = modes.shape[1]
    kept = distinct(modes, hvals)
    w, v = np.linalg.eigh(0.5 * (neg_h[kept] + np.swapaxes(neg_h[kept], -1, -2)))
    w = np.clip(w, 0.25, None)  # curvature floor: variance at most 4 per direction
    covs = (v / w[:, None, :]) @ np.swapaxes(v, -1, -2) * INFLATE**2
    logmass = hvals[kept] + 0.5 * (n * _LOG_2PI - np.sum(np.log(w), axis=1))
    sel = logmass >= logmass.max() - math.log(1e3)
    kept, covs, logmass = kept[sel], covs[sel], logmass[sel]
    mass = np.exp(logmass - logmass.max())
    comp_w = (1.0 - DEFENSIVE) * mass / mass.sum()
    means = modes[kept]
    if wide is not None:  # a centred N(0, scale^2 I) holding weight of the modes' share
        weight, scale = wide
        comp_w = np.append((1.0 - weight / (1.0 - DEFENSIVE)) * comp_w, weight)
        means = np.concatenate([means, np.zeros((1, n))])
        covs = np.concatenate([covs, scale**2 * np.eye(n)[None]])
    mixture = DefensiveMixture.from_covariances(np.concatenate([[DEFENSIVE], comp_w]), means, covs)
    return mixture, kept


def mixture_pilot(mixture: DefensiveMixture, log_p, n_mix: int, gen: np.random.Generator):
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
    a = mixture.stratified(gen, sizes)
    log_t = mixture.log_weight(a, stacked=True) + log_p(a)
    t = np.exp(log_t - log_t.max())
    ends = np.cumsum(sizes)
    parts = [t[end - m : end] for m, end in zip(sizes, ends, strict=True)]
    means = [tk.mean() for tk in parts]
    p_hat = float(np.dot(alphas, means))
    second = float(np.dot(alphas, [np.mean(tk * tk) for tk in parts]))
    cv = math.sqrt(max(second - p_hat * p_hat, 0.0)) / p_hat if p_hat > 0 else float("inf")
    log_p_hat = math.log(p_hat) + float(log_t.max()) if p_hat > 0 else -math.inf
    ney = alphas * np.array([tk.std(ddof=1) for tk in parts])
    if not np.all(np.isfinite(ney)) or ney.sum() <= 0.0:
        return alphas, cv, a, log_t - log_p_hat
    beta = (1.0 - ALLOC_MIX) * ney / ney.sum() + ALLOC_MIX * alphas
    return beta / beta.sum(), cv, a, log_t - log_p_hat
