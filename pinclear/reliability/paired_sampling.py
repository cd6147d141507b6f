"""The pieces of the control-variate estimator: the control, its band, the paired chunks.

:func:`pinclear.reliability.control_variate.control_variate_pf` puts them together;
docs/methods.md ("The nonlinear model") derives the estimator and its bands.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from .._validate import choice
from ..errors import ReliabilityError
from .protocols import ConditionallyGaussian, ErrorLimitState, PairedLimitState, ScrewPairedLimitState
from .result import ReliabilityResult

#: Control variates of :func:`control_variate_pf`.
CONTROLS = ("auto", "linear", "quadratic")
#: ``control="auto"`` takes the quadratic control when the linear pilot's band is wider.
AUTO_BAND = 0.02
#: ``control="auto"`` stays linear beyond this many screw coordinates when the
#: second-order model needs differences (``m (m + 1)`` exact evaluations: 6320 at 80;
#: every mechanism pinclear builds has the exact Hessians instead).
AUTO_MAX_SCREWS = 80
#: Probability of the second-order errors outside the linear band (quadratic control).
COARSE_OUT = 0.02
#: Samples per angle draw in the quadratic control's nested screen (:func:`_nested_screen`).
NESTED = 16
#: The nested screen is used when fewer pilot samples than this are in the linear band
#: (where most are, drawing the rest of ``u`` given the error costs more than it saves).
NESTED_NEAR = 0.25
#: The fully evaluated inner band starts at ``INNER_FACTOR`` times the pilot's
#: ``INNER_Q`` quantile of the screen's relative error (within the band ``h``; the rest
#: of ``h`` is the 10x-weighted middle zone) until ten flips have been seen.
INNER_FACTOR = 3.0
INNER_Q = 0.9
#: Share of the target variance left to the quadratic control's p_ctrl at least.
QUADRATIC_SHARE = 0.3
#: Pilot share of loops that do not close from which every sample is evaluated exactly
#: (plain Monte Carlo): each such sample is a failure no control sees, so above this
#: share the pairs cost more than they save (docs/methods.md has the measurements).
PLAIN_UNCLOSED = 0.05
#: Exact evaluations pending over chunks before they are made in one batch (:func:`_settle`).
SETTLE_ROWS = 1024


def _quantile(values: np.ndarray, q: float) -> float:
    """``np.quantile(values, q)`` (its default ``"linear"`` method, the same floating-point
    steps) of a 1-d array with a scalar ``q``, by one partition: ``np.quantile`` imports
    ``numpy.ma`` on first use, which costs a one-pose command more than the whole check."""
    x = np.asarray(values, dtype=float).ravel()
    if np.isnan(x).any():
        return math.nan
    virtual = (x.size - 1) * q
    if virtual >= x.size - 1:
        return float(x.max())
    lo = math.floor(virtual)
    part = np.partition(x, [lo, lo + 1])
    a, b = float(part[lo]), float(part[lo + 1])
    t = virtual - lo
    return b - (b - a) * (1 - t) if t >= 0.5 else a + (b - a) * t


def _linear_of(ls: PairedLimitState) -> ErrorLimitState:
    """The first-order limit state of a paired one (refused when it is not one)."""
    if not isinstance(ls, PairedLimitState) or not isinstance(ls.linear, ErrorLimitState):
        raise ReliabilityError(
            f"the control variate needs a paired limit state with errors(u) and a .linear limit state "
            f"on the same u (a NonlinearLimitState); {type(ls).__name__} is not one"
        )
    return ls.linear


def _e_t(ls, u: np.ndarray) -> np.ndarray:
    err = ls.errors(u)
    out = np.sqrt(np.einsum("ij,ij->i", np.nan_to_num(err, posinf=0.0), np.nan_to_num(err, posinf=0.0)))
    out[~np.all(np.isfinite(err), axis=1)] = np.inf
    return out


def _linear_pf(
    linear, target_cov: float, seed: int, max_samples: int, budget: int | None = None
) -> ReliabilityResult:
    """``p_lin`` by the exact method (or a large Monte Carlo where it does not apply), to
    ``target_cov``; ``budget``: never more samples than that (to the target within it
    where it holds the exact method's first replicates, else exactly that many)."""
    from . import estimate

    if budget is None:
        size: dict = {"target_cov": target_cov, "max_samples": max_samples}
    elif budget >= _FIRST_BATCH:
        size = {"target_cov": target_cov, "max_samples": min(max_samples, budget)}
    else:  # the exact method rounds a count up to whole replicates (multiples of 128 at most)
        size = {"n_samples": max(2, budget - budget % _REPLICATE_STEP)}
    if isinstance(linear, ConditionallyGaussian):
        try:
            return estimate(linear, "exact", seed=seed, **size)
        except ReliabilityError:
            pass
    return estimate(linear, "mc", seed=seed, **size)


#: The exact method's sample count up to which ``max_samples`` could be overrun by its
#: first replicates (at and above it, it is honoured).
_FIRST_BATCH = 4096
_REPLICATE_STEP = 128


class _Tally(NamedTuple):
    """Running sums of the per-sample difference contributions ``z``: in groups of
    samples that share their clearance angles (the nested screen), the squares are of
    the group sums ``S_g`` (with sizes ``K_g``), so the standard error stays honest."""

    n: int = 0
    total: float = 0.0
    squares: float = 0.0
    evaluated: int = 0
    flips: int = 0
    unclosed: int = 0
    exact_flips: int = 0
    widest: float = 0.0
    hits: float = 0.0  # the control's failures (weighted like z)
    cross: float = 0.0  # sum K_g S_g
    sizes2: int = 0  # sum K_g^2

    def add(self, z, n_chunk: int, evaluated: int, unclosed: int, flips=0, widest=0.0, hits=0, group=1):
        sums = z if group == 1 else np.add.reduceat(z, np.arange(0, z.size, group))
        sizes = np.minimum(group, z.size - np.arange(0, z.size, group)) if group > 1 else 1
        return _Tally(
            self.n + n_chunk,
            self.total + float(z.sum()),
            self.squares + float((sums * sums).sum()),
            self.evaluated + evaluated,
            self.flips + int(np.count_nonzero(z)),
            self.unclosed + unclosed,
            self.exact_flips + flips,
            max(self.widest, widest),
            self.hits + hits,
            self.cross + float((sizes * sums).sum()),
            self.sizes2 + int(np.sum(np.broadcast_to(sizes, sums.shape) ** 2)),
        )

    @property
    def p_control(self) -> float:
        """Rough ``p_ctrl`` from the pairs (only to size the exact method's target)."""
        return self.hits / self.n if self.n else 0.0

    @property
    def mean(self) -> float:
        return self.total / self.n if self.n else 0.0

    @property
    def std_error(self) -> float:
        """Standard error of the mean, at least ``sqrt(3) / n`` (a flip rate that few
        samples cannot rule out: no premature stop on a run of zero flips)."""
        if self.n < 2:
            return math.inf
        if self.sizes2 == self.n:  # single samples
            var = max(self.squares / self.n - self.mean**2, 0.0) / self.n
        else:  # sum_g (S_g - K_g mean)^2 / n^2
            var = (
                max(self.squares - 2.0 * self.mean * self.cross + self.mean**2 * self.sizes2, 0.0) / self.n**2
            )
        return max(math.sqrt(var), math.sqrt(3.0) / self.n)


class _Control(NamedTuple):
    """The control variate: its limit state (``p_ctrl`` by the exact method) and the cheap
    errors ``u -> (e_ctrl, e_screen)`` on the pairs (``e_screen`` picks the band). With
    ``coarse`` (the linear ``e_T``), ``cheap`` is evaluated only within ``coarse_band``
    of ``e_max`` in the linear ``e_T`` (and with probability ``COARSE_OUT`` beyond)."""

    name: str
    state: Any
    cheap: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
    setup_evaluations: int = 0
    floor: float = 0.01
    coarse: Callable[[np.ndarray], np.ndarray] | None = None
    coarse_band: float = 1.0
    nested: bool = False


def _control(ls, linear, control: str) -> _Control:
    """``"linear"``, or ``"quadratic"`` (the conditional second-order model as the control,
    the full second-order model as the screen); ``"auto"``: quadratic where it applies."""
    control = choice("control", control, CONTROLS)
    screws = isinstance(ls, ScrewPairedLimitState) and ls.screw_backend is not None
    res = linear.clearances
    usable = isinstance(linear, ConditionallyGaussian) and res.xi == "independent" and screws
    differenced = not isinstance(ls, ScrewPairedLimitState) or ls.exact_hessians is None
    if control == "auto" and differenced and 6 * res.n_joints + len(res.actuated_names) > AUTO_MAX_SCREWS:
        usable = False  # m (m + 1) exact evaluations for the Hessians: too many for auto
    if control == "linear" or (control == "auto" and not usable):
        e_lin = lambda u: (_e_t(linear, u),) * 2  # noqa: E731
        return _Control("linear", linear, e_lin)
    if not usable:
        raise ReliabilityError(
            "control 'quadratic' needs a nonlinear limit state with a screw backend whose linear "
            "model is conditionally Gaussian (clearance xi='independent'); use control 'linear'"
        )
    from ..limit_state import ConditionalQuadraticLimitState, quadratic_model

    model = quadratic_model(ls)
    if model is None:
        if control == "quadratic":
            raise ReliabilityError("control 'quadratic': the exact model failed at a finite-difference point")
        return _control(ls, linear, "linear")

    def cheap(u):
        _, quad, cond = model.all_errors(u)
        return np.linalg.norm(cond, axis=1), np.linalg.norm(quad, axis=1)

    state = ConditionalQuadraticLimitState(model)
    return _Control("quadratic", state, cheap, model.n_evaluations, 0.002, lambda u: _e_t(linear, u))


def _band(ctrl: _Control, u: np.ndarray, e_nl: np.ndarray, e_max: float) -> tuple[float, int, float, float]:
    """Half-width ``h`` of the band, relative to ``e_max``, from the pilot's exact errors;
    the pilot's flips, their largest margin and the first inner band."""
    e_scr = ctrl.cheap(u)[1]
    ok = np.isfinite(e_nl) & (e_scr > 0.0)
    if not ok.any():
        return 1.0, 0, 0.0, 1.0
    rel = np.abs(e_nl[ok] - e_scr[ok]) / e_scr[ok]
    h = float(min(1.0, max(ctrl.floor, 3.0 * _quantile(rel, 0.99))))
    inner = float(min(h, max(ctrl.floor, INNER_FACTOR * _quantile(rel, INNER_Q))))
    flipped = (e_nl > e_max) != (e_scr > e_max)
    widest = float(np.abs(e_scr[flipped] / e_max - 1.0).max()) if flipped.any() else 0.0
    return h, int(np.count_nonzero(flipped)), widest, inner


class _Bands(NamedTuple):
    """Inclusion probability of an exact evaluation, by the relative margin
    ``m = |e_screen / e_max - 1|``: 1 for ``m < inner``, ``mid`` for ``inner <= m < h``,
    ``out`` beyond (``inner`` shrinks to twice the largest margin of a flip seen in
    earlier chunks once 10 flips have been seen)."""

    h: float
    inner: float
    mid: float
    out: float

    def inclusion(self, m: np.ndarray) -> np.ndarray:
        return np.where(m < self.inner, 1.0, np.where(m < self.h, self.mid, self.out))


def _nested_screen(linear, gen, k: int):
    """``k`` paired samples drawn as angle draws shared by ``NESTED`` samples each.

    Given the angles ``a`` the linear error is ``mean + J u`` (:meth:`conditional_affine`),
    ``N(mean, R R^T)`` (:meth:`conditional_gaussian`, ``R`` its Cholesky factor): its
    value for each sample is ``mean + R w`` with ``w ~ N(0, I_3)``
    (3 normals, not ``dim``), and the rest of ``u`` is drawn only for the samples that need
    it, given ``w``: ``u = v + Q^T (w - Q v)`` with ``Q = R^-1 J`` (orthonormal rows) and
    ``v`` standard normal off the angles, which is standard normal again with ``Q u = w``.
    Returns the linear ``e_T`` ``(k,)`` and ``complete(rows) -> u[rows]``; None where a
    conditional covariance is singular (then the chunk is drawn plainly)."""
    ai = np.asarray(linear.angle_indices)
    a = gen.standard_normal((-(-k // NESTED), ai.size))
    mean, cov = linear.conditional_gaussian(a)
    try:
        r = np.linalg.cholesky(cov)
    except np.linalg.LinAlgError:
        return None
    group = np.arange(k) // NESTED
    w = gen.standard_normal((a.shape[0] * NESTED, 3))  # the last group's surplus unused
    w0, w1, w2 = (w[:, i].reshape(a.shape[0], NESTED) for i in range(3))
    e0 = mean[:, :1] + r[:, 0, :1] * w0  # mean + R w, R lower triangular
    e1 = mean[:, 1:2] + r[:, 1, :1] * w0 + r[:, 1, 1:2] * w1
    e2 = mean[:, 2:] + r[:, 2, :1] * w0 + r[:, 2, 1:2] * w1 + r[:, 2, 2:] * w2
    e_lin = np.sqrt(e0 * e0 + e1 * e1 + e2 * e2).ravel()[:k]

    def complete(rows: np.ndarray) -> np.ndarray:
        needed, g = np.unique(group[rows], return_inverse=True)
        rr, j = r[needed][g], linear.conditional_affine(a[needed])[1][g]
        q0 = j[:, 0] / rr[:, 0, 0, None]  # Q = R^-1 J by forward substitution
        q1 = (j[:, 1] - rr[:, 1, 0, None] * q0) / rr[:, 1, 1, None]
        q2 = (j[:, 2] - rr[:, 2, 0, None] * q0 - rr[:, 2, 1, None] * q1) / rr[:, 2, 2, None]
        v = gen.standard_normal((rows.size, linear.dim))
        v[:, ai] = 0.0
        dw = w[rows] - np.stack([np.einsum("nd,nd->n", qi, v) for qi in (q0, q1, q2)], axis=1)
        u = v + dw[:, :1] * q0 + dw[:, 1:2] * q1 + dw[:, 2:] * q2
        u[:, ai] = a[needed][g]
        return u

    return e_lin, complete


def _coarse_stage(ls, ctrl: _Control, gen, k: int):
    """The quadratic control's first stage: the linear ``e_T`` of ``k`` samples (nested
    where it applies), the second-order errors of those near ``e_max`` in it (and of the
    others with probability ``COARSE_OUT``). Returns ``e_ctrl, e_scr, w, rows(idx)``, the
    group size and the control's failures (the linear ones plus the weighted changes)."""
    nested = _nested_screen(ls.linear, gen, k) if ctrl.nested else None
    assert ctrl.coarse is not None  # the first stage exists for controls with a coarse screen
    if nested is None:
        u = gen.standard_normal((k, ls.dim))
        e_lin, complete, group = ctrl.coarse(u), (lambda rows: u[rows]), 1
    else:
        (e_lin, complete), group = nested, NESTED
    p1 = np.where(np.abs(e_lin / ls.e_max - 1.0) < ctrl.coarse_band, 1.0, COARSE_OUT)
    sel = gen.random(k) < p1
    w = np.where(sel, 1.0 / p1, 0.0)
    e_ctrl, e_scr = e_lin.copy(), e_lin.copy()
    chosen = np.flatnonzero(sel)
    u_sel = complete(chosen)
    if chosen.size:
        e_ctrl[chosen], e_scr[chosen] = ctrl.cheap(u_sel)
    change = (e_ctrl[chosen] > ls.e_max).astype(float) - (e_lin[chosen] > ls.e_max)
    hits = float(np.count_nonzero(e_lin > ls.e_max) + np.dot(w[chosen], change))
    return e_ctrl, e_scr, w, (lambda idx: u_sel[np.searchsorted(chosen, idx)]), group, hits


def _chunk(ls, ctrl: _Control, gen, k: int, bands: _Bands):
    """Per-sample contributions ``z`` of one chunk, exact evaluations, unclosed loops,
    exact flips, their largest margin, the control's failures and the group size::

        z = (R1 / pi1) [(1_screen - 1_ctrl) + (R / pi) (1_nl - 1_screen)]

    with ``R ~ Bernoulli(pi)``, ``pi`` set by :class:`_Bands` before the chunk is drawn,
    and ``R1 ~ Bernoulli(pi1)`` the same for the second-order errors (``pi1 = 1``
    without a coarse stage): ``E[z] = p_nl - p_ctrl`` for any bands."""
    group = 1
    if ctrl.coarse is None:
        u = gen.standard_normal((k, ls.dim))
        e_ctrl, e_scr = ctrl.cheap(u)
        w = np.ones(k)
        rows = lambda idx: u[idx]  # noqa: E731
        hits = float(np.count_nonzero(e_ctrl > ls.e_max))
    else:  # the second-order errors only near e_max in the linear e_T (and weighted beyond)
        e_ctrl, e_scr, w, rows, group, hits = _coarse_stage(ls, ctrl, gen, k)
    margin = np.abs(e_scr / ls.e_max - 1.0)
    pi = bands.inclusion(margin)
    idx = np.flatnonzero((w > 0.0) & (gen.random(k) < pi))
    z = w * ((e_scr > ls.e_max).astype(float) - (e_ctrl > ls.e_max))
    u_idx = rows(idx) if idx.size else np.empty((0, ls.dim))
    return _Part(z, k, hits, group, idx, u_idx, w[idx] / pi[idx], e_scr[idx] > ls.e_max, margin[idx])


class _Part(NamedTuple):
    """A chunk whose exact evaluations are still to come (:func:`_settle`): its ``z``
    without them, and the rows ``idx`` to evaluate with their weights ``w / pi``."""

    z: np.ndarray
    k: int
    hits: float
    group: int
    idx: np.ndarray
    u: np.ndarray
    coef: np.ndarray
    screen_fails: np.ndarray
    margin: np.ndarray


def _settle(ls, tally: _Tally, parts: list) -> _Tally:
    """The exact evaluations of the pending chunks, in one call (a batch of re-closures
    has a fixed cost of ~2 ms), added to the tally chunk by chunk."""
    sizes = [p.idx.size for p in parts]
    e_all = _e_t(ls, np.concatenate([p.u for p in parts])) if sum(sizes) else np.empty(0)
    for p, e_nl in zip(parts, np.split(e_all, np.cumsum(sizes)[:-1]), strict=True):
        d = (e_nl > ls.e_max).astype(float) - p.screen_fails
        z = p.z.copy()
        z[p.idx] += p.coef * d
        flipped = d != 0.0
        widest = float(p.margin[flipped].max()) if flipped.any() else 0.0
        unclosed = int(np.count_nonzero(~np.isfinite(e_nl)))
        flips = int(np.count_nonzero(flipped))
        tally = tally.add(z, p.k, p.idx.size, unclosed, flips, widest, p.hits, p.group)
    return tally


def _pick_control(ls, linear, control: str, gen, pilot: int) -> tuple[tuple | None, float]:
    """The control and its band from one pilot (``"auto"``: quadratic when the linear
    band is wider than ``AUTO_BAND``), and the pilot's share of loops that did not close
    (None instead of the control when it is ``PLAIN_UNCLOSED`` or more)."""
    u = gen.standard_normal((pilot, ls.dim))
    e_nl = _e_t(ls, u)
    unclosed = float(np.mean(~np.isfinite(e_nl)))
    if unclosed >= PLAIN_UNCLOSED:  # failures no control sees: no control at all
        return None, unclosed
    ctrl = _control(ls, linear, "linear" if control == "auto" else control)
    band = _band(ctrl, u, e_nl, ls.e_max)
    if control == "auto" and band[0] > AUTO_BAND:  # the first-order model is visibly off
        quad = _control(ls, linear, "auto")
        if quad.name == "quadratic":
            ctrl, band = quad, _band(quad, u, e_nl, ls.e_max)
    if ctrl.coarse is not None:
        coarse = _coarse_band(ctrl, u)
        near = float(np.mean(np.abs(ctrl.coarse(u) / ls.e_max - 1.0) < coarse))
        ctrl = ctrl._replace(coarse_band=coarse, nested=NESTED > 1 and near < NESTED_NEAR)
    return (ctrl, band), unclosed


def _coarse_band(ctrl: _Control, u: np.ndarray) -> float:
    """Band of the linear ``e_T`` outside which the second-order errors are rarely
    needed: three times the 99th percentile of their relative distance to it."""
    assert ctrl.coarse is not None
    e_lin = ctrl.coarse(u)
    e_ctrl, e_scr = ctrl.cheap(u)
    ok = e_lin > 0.0
    if not ok.any():
        return 1.0
    rel = np.maximum(np.abs(e_ctrl[ok] - e_lin[ok]), np.abs(e_scr[ok] - e_lin[ok])) / e_lin[ok]
    return float(min(1.0, max(0.01, 3.0 * _quantile(rel, 0.99))))
