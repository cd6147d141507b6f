"""First-order reliability (FORM, paper Appendix A.2) with every design point it finds.

The design point ``u*`` minimises ``||u||`` on ``g(u) = 0`` (paper Eq. 21). It is found
by the improved Hasofer-Lind-Rackwitz-Fiessler iteration (iHLRF, Zhang and Der
Kiureghian 1995): the HL-RF direction with an Armijo line search on the merit
function ``0.5 ||u||^2 + c |g(u)|``. Convergence needs both the KKT condition (``u``
parallel to ``grad g``) and ``|g(u*)| <= tol * e_max``.

Unlike the paper, whose implementation used finite-difference derivatives with a step
``iota`` tuned by trial and error, pinclear uses the limit state's exact gradient (and
exact Hessian for the curvature checks): there is no step to tune.

The failure set of a clearance limit state is the outside of an ellipsoidal cylinder
(CONVENTIONS 8): it has several design points. :func:`find_design_points` therefore
runs iHLRF from many starts (the rays along plus and minus the gradient at the origin,
the rays of random directions that reach the failure surface soonest, and the mirror
images of every point found) and keeps each distinct local minimum. A stationary
point with ``1 + beta kappa_j < 0`` for some principal curvature is a saddle of the
distance, not a design point: the search steps off it along that curvature direction.

Two FORM answers are computed (``variant``):

- ``"single"``: ``p_f = Phi(-beta_min)`` at the nearest design point, as in the paper;
- ``"multi"`` (default): the series system of the tangent half-spaces at all design
  points, ``p_f = 1 - Phi_m(beta; R)`` with ``R_ij = alpha_i . alpha_j``, which is the
  better estimate on these failure sets.

Both are always in ``extras``; ``variant`` picks which one is ``p_f``.
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.stats import multivariate_normal, norm

from ..errors import InvalidParameterError, ReliabilityError
from .diagnostics import (
    CountingLimitState,
    SubsetProbe,
    default_r_max,
    ray_scan,
    subset_probe,
    wrap,
)
from .mc import resolve_seed
from .result import DesignPoint, Diagnostics, ReliabilityResult

__all__ = [
    "find_design_points",
    "form",
    "principal_curvatures",
    "series_system",
]

#: Largest number of design points combined with the exact multivariate normal CDF;
#: beyond it, Ditlevsen's bounds (the upper bound is reported).
MAX_EXACT_UNION = 10
#: An approximation is called untrusted when a check moves ``p_f`` by more than this
#: factor (either way).
TRUST_RATIO = 1.25
#: Default samples per level of the independent subset-simulation check (0 disables it).
DEFAULT_CHECK = 2000
#: Log-scale standard errors of the probe beyond which an approximation is flagged.
PROBE_SIGMAS = 3.5
#: Probe failure samples used as extra starts of the design-point search.
PROBE_STARTS = 16


def _check_positive_int(name: str, value, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise InvalidParameterError(f"{name}={value!r} must be an integer >= {minimum}")
    return int(value)


def _check_tol(name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = float("nan")
    if not (math.isfinite(v) and 0.0 < v < 1.0):
        raise InvalidParameterError(f"{name}={value!r} must be a number in (0, 1)")
    return v


# -- iHLRF --------------------------------------------------------------------------
def _ihlrf(ls: CountingLimitState, u0: np.ndarray, tol: float, max_iter: int,
           known: list[np.ndarray] | None = None) -> tuple[np.ndarray, bool, int]:
    """One iHLRF search from ``u0``: ``(u, converged, iterations)``.

    With ``known`` points, the search stops early (returning ``converged=True`` and
    the known point) once it is near one of them and near the surface: it would only
    find that point again.
    """
    u = np.asarray(u0, dtype=float).copy()
    g = ls.value1(u)
    grad = ls.gradient(u)
    scale = ls.e_max
    for it in range(max_iter):
        gn = float(np.linalg.norm(grad))
        if gn == 0.0:
            return u, False, it
        un = float(np.linalg.norm(u))
        if known and abs(g) <= 1e-2 * scale:
            for k in known:
                if np.linalg.norm(u - k) <= 1e-2 * max(1.0, un):
                    return k.copy(), True, it
        normal = grad / gn
        kkt = float(np.linalg.norm(u - (u @ normal) * normal)) / max(un, 1.0)
        if abs(g) <= tol * scale and kkt <= tol:
            return u, True, it
        d = ((grad @ u - g) / gn**2) * grad - u
        if not np.all(np.isfinite(d)):
            return u, False, it
        # penalty of the merit function (Zhang and Der Kiureghian; the second term only
        # away from the surface, where it does not blow up)
        c = un / gn
        if abs(g) > max(tol, 1e-3) * scale:
            c = max(c, 0.5 * float(np.linalg.norm(u + d)) ** 2 / abs(g))
        c *= 2.0
        merit = 0.5 * un**2 + c * abs(g)
        slope = float((u + c * np.sign(g) * grad) @ d)
        lam = 1.0
        for _ in range(40):
            trial = u + lam * d
            g_trial = ls.value1(trial)
            if 0.5 * float(trial @ trial) + c * abs(g_trial) <= merit + 0.5 * lam * min(slope, 0.0):
                break
            lam *= 0.5
        else:
            return u, False, it
        u, g = trial, g_trial
        grad = ls.gradient(u)
    return u, False, max_iter


def principal_curvatures(ls: CountingLimitState, u: np.ndarray, grad: np.ndarray | None = None
                         ) -> tuple[np.ndarray, np.ndarray]:
    """Principal curvatures of ``g = 0`` at ``u`` and their tangent directions.

    ``kappa = eig(B^T H B) / |grad g|`` with ``H`` the exact Hessian of ``g`` and ``B``
    an orthonormal basis of the tangent plane. Sign convention: **kappa > 0 where the
    failure surface curves away from the origin** (the failure set is locally smaller
    than FORM's half-space and SORM's p_f is below FORM's), kappa < 0 where it curves
    towards the origin. With this convention ``g = beta - u_n + 0.5 sum kappa_j y_j^2``
    has curvatures ``kappa_j``, and Breitung's formula reads
    ``Phi(-beta) prod (1 + beta kappa_j)^(-1/2)``.

    Returns:
        ``kappa`` ``(dim-1,)`` increasing, and ``(dim, dim-1)`` tangent directions.
    """
    u = np.asarray(u, dtype=float)
    grad = ls.gradient(u) if grad is None else grad
    gn = float(np.linalg.norm(grad))
    if gn == 0.0:
        raise ReliabilityError("the gradient vanishes at the design point: curvatures undefined")
    hess = ls.hessian(u)
    q, _ = np.linalg.qr(np.column_stack([grad / gn, np.eye(ls.dim)]))
    basis = q[:, 1:ls.dim]
    kappa, vec = np.linalg.eigh(basis.T @ hess @ basis / gn)
    return kappa, basis @ vec


def _ray_start(ls: CountingLimitState, direction: np.ndarray, r_max: float) -> np.ndarray | None:
    """First failure-boundary point along ``direction``, or None."""
    if not np.any(direction):
        return None
    scan = ray_scan(ls, direction[None], r_max=r_max, step=0.25)
    c = scan.first_crossing()[0]
    return None if not np.isfinite(c) else scan.directions[0] * c


def _design_point(ls: CountingLimitState, u: np.ndarray, converged: bool, g0: float,
                  with_curvatures: bool) -> tuple[DesignPoint, np.ndarray | None]:
    grad = ls.gradient(u)
    gn = float(np.linalg.norm(grad))
    alpha = -grad / gn if gn > 0 else np.zeros(ls.dim)
    beta = float(np.linalg.norm(u)) * (1.0 if g0 >= 0.0 else -1.0)
    kappa = vec = None
    if with_curvatures and gn > 0:
        kappa, vec = principal_curvatures(ls, u, grad)
    dp = DesignPoint(u=u.copy(), beta=beta, importance=alpha**2, curvatures=kappa,
                     converged=converged)
    return dp, vec


def find_design_points(
    limit_state,
    *,
    n_starts: int = 8,
    seed: int | None = 0,
    rng: np.random.Generator | None = None,
    tol: float = 1e-6,
    max_iter: int = 200,
    starts: np.ndarray | None = None,
    max_points: int = 20,
    r_max: float | None = None,
    dedupe_distance: float = 1e-3,
) -> tuple[DesignPoint, ...]:
    """Every distinct design point a multi-start iHLRF search finds, by increasing beta.

    Starts, in order: the origin (the paper's single start), the failure-boundary
    point of the ray along ``+grad g(0)``; the boundary points of the ``n_starts`` random rays (out of
    ``8 n_starts``) that reach the surface soonest; any ``starts`` given; and the
    mirror image ``-u*`` (its ray's boundary point) of each point found and, for the
    points within ``SYMMETRY_BETA_MARGIN`` of the best, the single-angle mirrors of
    :func:`_symmetry_starts` (clearance limit states only). A converged
    point that is a saddle of the distance (``1 + beta kappa_j < 0``) is left along
    its offending curvature direction, both ways, and dropped when that leads to a
    nearer point. Points closer than ``dedupe_distance * max(1, beta)`` are merged.

    Args:
        limit_state: Any object with ``dim``, ``e_max``, ``value``, ``gradient`` (and
            ``hessian`` for the curvatures, which are then stored on each point).
        n_starts: Random-ray starts.
        seed: Seed of the random directions (ignored when ``rng`` is given).
        rng: Explicit generator.
        tol: Convergence tolerance on both ``|g|/e_max`` and the KKT residual.
        max_iter: iHLRF iterations per start.
        starts: Extra starting points ``(k, dim)`` (e.g. a probe's boundary points).
        max_points: Stop after this many distinct points.
        r_max: Radius of the ray scans (default: the ``chi^2`` 1e-20 tail).
        dedupe_distance: Relative distance under which two points are one.

    Raises:
        ReliabilityError: no start reaches the failure surface within ``r_max``, or no
            search converges.
    """
    ls = wrap(limit_state)
    n_starts = _check_positive_int("n_starts", n_starts, 0)
    max_iter = _check_positive_int("max_iter", max_iter)
    max_points = _check_positive_int("max_points", max_points)
    tol = _check_tol("tol", tol)
    gen, _ = resolve_seed(seed, rng)
    dim = ls.dim
    r_max = default_r_max(dim) if r_max is None else float(r_max)
    with_curv = ls.has_hessian
    g0 = ls.value1(np.zeros(dim))
    grad0 = ls.gradient(np.zeros(dim))

    queue: list[np.ndarray] = [np.zeros(dim)]  # the paper's start: iHLRF from the origin
    a0 = -grad0 * (1.0 if g0 >= 0 else -1.0)
    s = _ray_start(ls, -a0, r_max)
    if s is not None:
        queue.append(s)
    if n_starts:
        z = gen.standard_normal((8 * n_starts, dim))
        scan = ray_scan(ls, z, r_max=r_max, step=0.5)
        first = scan.first_crossing()
        for i in np.argsort(first)[:n_starts]:
            if np.isfinite(first[i]):
                queue.append(scan.directions[i] * first[i])
    if starts is not None:
        extra = np.atleast_2d(np.asarray(starts, dtype=float))
        if extra.shape[1] != dim:
            raise InvalidParameterError(f"starts has {extra.shape[1]} columns; expected {dim}")
        queue.extend(list(extra))
    if not queue:
        raise ReliabilityError(
            f"no ray from the origin reaches the failure surface within radius {r_max:.1f}: "
            f"p_f is below about {_tail_beyond(dim, r_max):.1e}; use a sampling method")

    found: list[DesignPoint] = []
    dropped: list[np.ndarray] = []
    n_failed = 0
    while queue and len(found) < max_points:
        u0 = queue.pop(0)
        u, conv, _ = _ihlrf(ls, u0, tol, max_iter, [p.u for p in found] + dropped)
        if not conv:
            n_failed += 1
            continue
        beta_abs = float(np.linalg.norm(u))
        close = dedupe_distance * max(1.0, beta_abs)
        if any(np.linalg.norm(u - p.u) <= close for p in found) or any(
                np.linalg.norm(u - p) <= close for p in dropped):
            continue
        dp, vec = _design_point(ls, u, conv, g0, with_curv)
        if dp.curvatures is not None and abs(dp.beta) > 0:
            factor = 1.0 + dp.beta * dp.curvatures
            j = int(np.argmin(factor))
            if factor[j] < -1e-6:
                # a saddle of the distance: step off it along the offending direction
                dropped.append(u)
                step = 0.5 * max(1.0, beta_abs)
                for sgn in (1.0, -1.0):
                    s = _ray_start(ls, u + sgn * step * vec[:, j], r_max)
                    if s is not None:
                        queue.insert(0, s)
                continue
        found.append(dp)
        s = _ray_start(ls, -u, r_max)
        if s is not None:
            queue.append(s)
        if dp.beta <= min(p.beta for p in found) + SYMMETRY_BETA_MARGIN:
            queue.extend(_symmetry_starts(ls, u, r_max))
    if not found:
        raise ReliabilityError(
            f"iHLRF did not converge from any of {n_failed} starts within max_iter={max_iter} "
            f"(tol={tol}); raise max_iter or tol")
    return tuple(sorted(found, key=lambda p: p.beta))


#: Design points within this margin of the smallest beta found seed the single-angle
#: mirror starts (``Phi(-beta)`` falls by ~1e-3 to 1e-4 over it at betas of 3-5).
SYMMETRY_BETA_MARGIN = 2.0


def _symmetry_starts(ls, u: np.ndarray, r_max: float) -> list[np.ndarray]:
    """Starts at the single-angle mirrors of a design point ``u``.

    For limit states that expose ``angle_indices`` (the clearance limit states), the
    arm's near-symmetries pair the failure branches by a sign flip of one clearance
    angle's normal, ``u_j -> -u_j``: the boundary point of the ray through each such
    mirror (``|u_j| > 0.5``) is a start. At Table-2 pose b of the 3R the search from
    the usual starts missed two of the five design points that carry probability in
    one seed out of four (IS 4% low there); these starts find them. (The exact periodic
    images ``u_j +- P_j`` were tried too: as many design points again, mostly beyond
    beta + 4, at 3-4x the time.)
    """
    idx = getattr(getattr(ls, "inner", ls), "angle_indices", None)
    if idx is None:
        return []
    out = []
    for j in np.asarray(idx):
        if abs(u[j]) > 0.5:
            v = u.copy()
            v[j] = -v[j]
            s = _ray_start(ls, v, r_max)
            if s is not None:
                out.append(s)
    return out


def _tail_beyond(dim: int, r: float) -> float:
    """``P(||u|| > r)`` in ``dim`` dimensions."""
    from scipy.stats import chi2

    return float(chi2.sf(r * r, dim))


# -- series system --------------------------------------------------------------------
def _alphas(points) -> np.ndarray:
    """Unit normals ``alpha_i`` (towards failure) of the design points, ``(m, dim)``."""
    rows = []
    for p in points:
        n = float(np.linalg.norm(p.u))
        if n == 0.0:
            raise ReliabilityError("a design point at the origin has no direction")
        rows.append(p.u / p.beta if p.beta != 0 else p.u / n)
    return np.array(rows)


#: Series system: a half-space whose own probability is below this fraction of the union
#: so far is left out of the exact sum (its term is at most that; reported in the bounds).
NEGLIGIBLE_TERM = 1e-5


def series_system(betas, alphas) -> tuple[float, dict]:
    """``P(union_i {alpha_i . u > beta_i})`` for standard-normal ``u``.

    Exact (``1 - Phi_m(beta; R)``, ``R = alpha alpha^T``) for up to
    ``MAX_EXACT_UNION`` half-spaces, written as
    ``Phi(-beta_1) + sum_{i>1} P(Z_i > beta_i, Z_j <= beta_j for j < i)`` so small
    probabilities keep their digits (a term with ``Phi(-beta_i)`` below
    ``NEGLIGIBLE_TERM`` times the sum so far is skipped and added to the upper bound);
    beyond that, Ditlevsen's bounds, and the upper bound is returned.

    Args:
        betas: ``(m,)`` reliability indices.
        alphas: ``(m, dim)`` unit normals.

    Returns:
        ``p`` and a dict with ``method`` and ``bounds``.
    """
    b = np.asarray(betas, dtype=float).ravel()
    a = np.atleast_2d(np.asarray(alphas, dtype=float))
    if a.shape[0] != b.size:
        raise InvalidParameterError(f"{b.size} betas but {a.shape[0]} alphas")
    order = np.argsort(b)
    b, a = b[order], a[order]
    single = norm.sf(b)
    m = b.size
    if m == 1:
        p = float(single[0])
        return p, {"method": "single", "bounds": (p, p)}
    r = np.clip(a @ a.T, -1.0, 1.0)
    np.fill_diagonal(r, 1.0)

    def joint(idx, lower, upper) -> float:
        sub = r[np.ix_(idx, idx)]
        val = multivariate_normal.cdf(upper, mean=np.zeros(len(idx)), cov=sub,
                                      lower_limit=lower, allow_singular=True,
                                      abseps=max(1e-6 * single[0], 1e-300), releps=1e-3)
        return float(max(val, 0.0))

    if m <= MAX_EXACT_UNION:
        p = float(single[0])
        skipped = 0.0
        for i in range(1, m):
            if single[i] <= NEGLIGIBLE_TERM * p:
                # its term is at most Phi(-beta_i): negligible (and the m-dimensional
                # normal integral is the expensive part); kept in the upper bound
                skipped += float(single[i])
                continue
            idx = [i, *range(i)]
            lower = np.array([b[i]] + [-np.inf] * i)
            upper = np.array([np.inf] + list(b[:i]))
            p += joint(idx, lower, upper)
        p = min(p, 1.0)
        return p, {"method": "exact multivariate normal", "bounds": (p, min(p + skipped, 1.0))}
    pij = np.zeros((m, m))
    for i in range(m):
        for j in range(i):
            pij[i, j] = joint([i, j], np.array([b[i], b[j]]), np.array([np.inf, np.inf]))
    upper = float(single.sum() - sum(pij[i, :i].max() for i in range(1, m)))
    lower = float(single[0] + sum(max(0.0, single[i] - pij[i, :i].sum()) for i in range(1, m)))
    upper = min(upper, 1.0)
    return upper, {"method": "Ditlevsen upper bound", "bounds": (lower, upper)}


def union_of_points(points) -> tuple[float, dict]:
    """The series-system FORM probability of design points (see :func:`series_system`)."""
    return series_system([p.beta for p in points], _alphas(points))


# -- diagnostics shared with SORM -------------------------------------------------------
def curvature_factors(points) -> list[np.ndarray | None]:
    """Per point, ``1 + beta kappa_j`` (None when curvatures are unknown)."""
    return [None if p.curvatures is None else 1.0 + p.beta * p.curvatures for p in points]


def _ratio_off(a: float, b: float) -> float:
    if a <= 0 or b <= 0:
        return math.inf
    return max(a / b, b / a)


def run_probe(ls: CountingLimitState, check: int, gen: np.random.Generator
              ) -> SubsetProbe | None:
    """The independent subset-simulation probe with ``check`` samples per level (0: none)."""
    if not check:
        return None
    return subset_probe(ls, gen, n_per_level=check)


def probe_check(p: float, probe: SubsetProbe | None, what: str) -> tuple[list[str], dict, bool]:
    """Compare an approximation ``p`` with the independent probe's ``p_f``.

    Flags ``p`` when it is off by more than ``TRUST_RATIO`` and by more than
    ``PROBE_SIGMAS`` of the probe's (log-scale) standard errors, so a noisy probe
    rarely flags a good answer; the probe resolves errors of about
    ``exp(PROBE_SIGMAS * cov)`` (1.4x at the default 2000 samples per level and
    p_f ~ 0.1, 2-3x at p_f ~ 1e-6).
    """
    if probe is None:
        return [], {}, True
    det = {"probe_p_f": probe.p_f, "probe_cov": probe.cov,
           "probe_evaluations": probe.n_evaluations, "probe_levels": len(probe.levels)}
    if probe.p_f <= 0.0:
        return ([f"the subset-simulation check found no failure; {what} could not be "
                 "checked"], det, True)
    ratio = p / probe.p_f
    det["ratio_to_probe"] = ratio
    # compare on the log scale: the probe's error is closer to log-normal
    sigma = math.log1p(probe.cov)
    far = abs(math.log(max(ratio, 1e-300))) > max(PROBE_SIGMAS * sigma, math.log(TRUST_RATIO))
    if far:
        return ([f"{what} p_f = {p:.3g} disagrees with an independent subset-simulation "
                 f"check, p_f = {probe.p_f:.3g} (CoV {probe.cov:.2f}, ratio {ratio:.3g}): do "
                 "not trust it; use method 'exact' or 'is'"], det, False)
    return [], det, True


def _form_diagnostics(points, variant: str, p_single: float, p_multi: float, union: dict,
                      n_failed_check: list[str], probe_det: dict, probe_ok: bool
                      ) -> Diagnostics:

    warnings: list[str] = []
    trusted = True
    if not all(p.converged for p in points):
        trusted = False
        warnings.append("a design-point search did not converge")
    if variant == "single" and len(points) > 1 and _ratio_off(p_multi, p_single) > TRUST_RATIO:
        trusted = False
        warnings.append(
            f"FORM found {len(points)} design points; single-point FORM keeps only the nearest "
            f"(beta = {points[0].beta:.3f}) and the union of all of them is "
            f"{p_multi / p_single:.3g} times larger: use variant='multi' or a sampling method")
    if union["method"].startswith("Ditlevsen"):
        lo, hi = union["bounds"]
        warnings.append(f"{len(points)} design points: series system bounded in "
                        f"[{lo:.3g}, {hi:.3g}], upper bound reported")
    undefined = []
    factors = curvature_factors(points)
    if any(f is None for f in factors):
        warnings.append("no Hessian: the curvature of the failure surface was not checked")
    corr = []
    for i, (pt, f) in enumerate(zip(points, factors, strict=True)):
        if f is None:
            continue
        if np.any(f <= 0.0):
            trusted = False
            undefined.append(f"breitung@{i}")
            warnings.append(
                f"at design point {i} (beta = {pt.beta:.3f}) 1 + beta kappa = {f.min():.3g} <= 0: "
                "the failure surface wraps around the origin there; first- and second-order "
                "approximations are meaningless")
            continue
        # Breitung's factor prod (1 + beta kappa)^-1/2, in logs (Phi(-beta) may underflow)
        c = float(np.exp(-0.5 * np.sum(np.log(f))))
        corr.append(c)
        if f.min() < 0.1:
            warnings.append(
                f"at design point {i} 1 + beta kappa = {f.min():.3g}: nearly a continuum of "
                "design points (the failure surface is almost a sphere about the origin)")
        if _ratio_off(c, 1.0) > TRUST_RATIO:
            trusted = False
            warnings.append(
                f"the failure surface is strongly curved at design point {i} (beta = "
                f"{pt.beta:.3f}, curvatures in [{pt.curvatures.min():.3g}, "
                f"{pt.curvatures.max():.3g}]): the second-order correction changes its "
                f"probability by a factor {c:.3g}, so FORM's linearisation is off")
    warnings.extend(n_failed_check)
    trusted = trusted and probe_ok
    return Diagnostics(
        n_design_points=len(points),
        curvatures=tuple(tuple(map(float, p.curvatures)) if p.curvatures is not None else ()
                         for p in points),
        undefined=tuple(undefined),
        trusted=trusted,
        warnings=tuple(warnings),
        details={"betas": [p.beta for p in points], "breitung_factors": corr,
                 "p_single": p_single, "p_multi": p_multi, "union": union["method"],
                 **probe_det},
    )


def form(
    limit_state,
    *,
    variant: str = "multi",
    n_starts: int = 8,
    seed: int | None = 0,
    rng: np.random.Generator | None = None,
    tol: float = 1e-6,
    max_iter: int = 200,
    multi: bool = True,
    check: int = DEFAULT_CHECK,
    design_points: tuple[DesignPoint, ...] | None = None,
    clearance=None,
) -> ReliabilityResult:
    """FORM ``p_f`` with every design point found and trust diagnostics.

    The paper's FORM (Appendix A.2) is ``variant="single"`` with ``multi=False``: one
    Rackwitz search from the origin and ``p_f = Phi(-beta)``; the paper evaluated the
    derivatives by finite differences, pinclear uses exact ones.

    Args:
        limit_state: Any object with ``dim``, ``e_max``, ``value(u)``, ``gradient(u)``
            (``hessian(u)`` enables the curvature checks).
        variant: ``"multi"`` (default): ``p_f`` is the series system of the tangent
            half-spaces at all design points; ``"single"``: ``Phi(-beta_min)``.
        n_starts: Random-ray starts of the design-point search.
        seed: Seed (random starts and the check); ignored when ``rng`` is given.
        rng: Explicit generator.
        tol: Convergence tolerance (``|g|/e_max`` and KKT residual).
        max_iter: iHLRF iterations per start.
        multi: Search from many starts (True) or only from the origin's iHLRF path
            (False, as the paper).
        check: Samples per level of the independent subset-simulation check (0
            disables it; its evaluations are counted). It compares its ``p_f`` with
            FORM's to set ``diagnostics.trusted``, and its failure samples are extra
            starts of the design-point search (``multi=True``), so design points that
            carry probability are not missed.
        design_points: Reuse design points found before (skips the search).
        clearance: The spec, recorded in the result.

    Returns:
        A :class:`ReliabilityResult` with ``std_error=None`` (an approximation, no
        error bar), ``beta`` the generalised index ``-Phi^-1(p_f)``, the design
        points, and ``extras`` holding ``p_single``, ``p_multi``, ``beta_min``.

    Raises:
        ReliabilityError: the limit state lacks the protocol or no design point is found.
        InvalidParameterError: a bad option.
    """
    if variant not in ("multi", "single"):
        raise InvalidParameterError(f"variant={variant!r} is not valid; valid: 'multi', 'single'")
    check = _check_positive_int("check", check, 0)
    start = time.perf_counter()
    ls = wrap(limit_state)
    gen, seed_used = resolve_seed(seed, rng)
    points, probe = search_with_probe(ls, design_points, multi=multi, n_starts=n_starts,
                                      gen=gen, tol=tol, max_iter=max_iter, check=check)
    n_search = ls.total
    p_single = float(norm.sf(points[0].beta))
    p_multi, union = union_of_points(points)
    p = p_multi if variant == "multi" else p_single
    msgs, det, ok = probe_check(p, probe, f"FORM ({variant})")
    diag = _form_diagnostics(points, variant, p_single, p_multi, union, msgs, det, ok)
    return ReliabilityResult(
        method="form", p_f=p, std_error=None, ci95=None, n_samples=0,
        n_evaluations=ls.total, seconds=time.perf_counter() - start, seed=seed_used,
        e_max=ls.e_max, component=getattr(limit_state, "component", "translation"),
        beta=float(-norm.ppf(p)) if 0.0 < p < 1.0 else None, design_points=points,
        diagnostics=diag, clearance=clearance,
        extras={"variant": variant, "p_single": p_single, "p_multi": p_multi,
                "beta_min": points[0].beta, "union": union["method"],
                "union_bounds": union["bounds"], "n_evaluations_search": n_search,
                "evaluations": ls.counts(), "derivatives": "exact"},
    )


def search_with_probe(ls: CountingLimitState, design_points, *, multi: bool, n_starts: int,
                      gen: np.random.Generator, tol: float, max_iter: int, check: int
                      ) -> tuple[tuple[DesignPoint, ...], SubsetProbe | None]:
    """Design points (given, multi-start, or the paper's single search) and the probe."""
    probe = run_probe(ls, check, gen)
    if design_points is not None:
        points = tuple(sorted(design_points, key=lambda p: p.beta))
        if not points:
            raise ReliabilityError("design_points is empty")
    elif multi:
        starts = None if probe is None else probe.diverse(PROBE_STARTS)
        points = find_design_points(ls, n_starts=n_starts, rng=gen, tol=tol, max_iter=max_iter,
                                    starts=starts if starts is not None and len(starts) else None)
    else:
        points = _origin_point(ls, tol, max_iter)
    return points, probe


def _origin_point(ls: CountingLimitState, tol: float, max_iter: int) -> tuple[DesignPoint, ...]:
    """The paper's single search: iHLRF from the origin."""
    g0 = ls.value1(np.zeros(ls.dim))
    u, conv, _ = _ihlrf(ls, np.zeros(ls.dim), tol, max_iter)
    if not conv:
        raise ReliabilityError(
            f"iHLRF from the origin did not converge within max_iter={max_iter} (tol={tol})")
    dp, _ = _design_point(ls, u, conv, g0, ls.has_hessian)
    return (dp,)
