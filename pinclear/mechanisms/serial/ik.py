"""Task-space points to configurations: position-only CLIK with damped least squares.

Each step is a damped least-squares step with damping that grows with the
remaining error (robust far from the target, Gauss-Newton near it), clamped to the
joint limits. Points are solved in the order given (regions list neighbours next to each other);
each point starts from the solution of the nearest point already solved, so the whole
region stays on the branch reached from the first seed (continuation). Points that do
not converge from there are retried from the user's seed and from the middle of the
joint limits; a solution counts only if it reaches the point within ``tol`` and lies
within the joint limits. Failures are reported, never dropped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ...errors import BadRegionError, InvalidParameterError
from ..protocol import IkResult
from .propagation import configuration, frame_id

__all__ = ["IkOptions", "IkResult", "solve_positions"]


@dataclass(frozen=True)
class IkOptions:
    """Settings of the position CLIK.

    Attributes:
        tol: Position tolerance in [m].
        max_iter: Iterations per attempt.
        damping: Constant damping ``lambda_0`` of the least-squares step in [m].
        error_damping: Error-proportional damping (Levenberg-Marquardt style): the
            step solves ``(J J^T + (lambda_0^2 + (c |e|)^2) I) y = e``, so far from the
            target the step is short along near-singular directions, and near it the
            iteration becomes Gauss-Newton. Dimensionless [m/rad per m].
        max_step: Largest joint step per iteration in [rad or m].
    """

    tol: float = 1e-8
    max_iter: int = 100
    damping: float = 1e-4
    error_damping: float = 0.5
    max_step: float = 0.5

    def __post_init__(self) -> None:
        for key in ("tol", "damping", "error_damping", "max_step"):
            v = getattr(self, key)
            if not (np.isfinite(v) and v > 0):
                raise InvalidParameterError(f"IK {key}={v!r} must be a positive number")
        if isinstance(self.max_iter, bool) or not isinstance(self.max_iter, int) or self.max_iter < 1:
            raise InvalidParameterError(f"IK max_iter={self.max_iter!r} must be a positive integer")


def _clik(model, data, fid, target, q0, lo, hi, opts: IkOptions) -> tuple[np.ndarray, float]:
    q = q0.copy()
    lam2 = opts.damping**2
    c2 = opts.error_damping**2
    err = np.inf
    for _ in range(opts.max_iter):
        jac = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        pin.updateFramePlacement(model, data, fid)
        e = target - data.oMf[fid].translation
        err = float(np.linalg.norm(e))
        if err < opts.tol:
            break
        dq = jac.T @ np.linalg.solve(jac @ jac.T + (lam2 + c2 * err * err) * np.eye(3), e)
        step = np.max(np.abs(dq))
        if step > opts.max_step:
            dq *= opts.max_step / step
        q = pin.integrate(model, q, dq)
        q = np.minimum(np.maximum(q, lo), hi)
    else:
        pin.framesForwardKinematics(model, data, q)
        err = float(np.linalg.norm(target - data.oMf[fid].translation))
    return q, err


def _spread_seeds(model, lo, hi, count: int) -> list[np.ndarray]:
    """``count`` deterministic configurations spread over the limited joints."""
    if count <= 0 or model.nq != model.nv:
        return []
    from scipy.stats import qmc

    finite = np.isfinite(lo) & np.isfinite(hi)
    unit = qmc.Halton(d=model.nq, scramble=False).random(count + 1)[1:]
    span_lo = np.where(finite, lo, -np.pi)
    span_hi = np.where(finite, hi, np.pi)
    return list(span_lo + (0.05 + 0.9 * unit) * (span_hi - span_lo))


def solve_positions(
    model: pin.Model,
    data: pin.Data | None,
    frame,
    points: np.ndarray,
    *,
    q_seed=None,
    options: IkOptions | None = None,
    n_extra_seeds: int = 12,
) -> IkResult:
    """Configurations placing ``frame``'s origin at each of ``points``.

    Args:
        model: Pinocchio model.
        data: Its data (created when None).
        frame: End-effector frame name or index.
        points: ``(P, 3)`` targets in [m].
        q_seed: Configuration that selects the branch (default: the middle of the
            joint limits, or neutral for unlimited joints).
        options: CLIK settings.
        n_extra_seeds: Deterministic fallback seeds spread over the joint limits
            (Halton points), tried when a point fails from its neighbour and the seed.

    Returns:
        An :class:`IkResult`; check :attr:`IkResult.success`.
    """
    opts = options or IkOptions()
    data = model.createData() if data is None else data
    fid = frame_id(model, frame)
    pts = np.atleast_2d(np.asarray(points, dtype=float))
    if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] == 0:
        raise BadRegionError(f"IK targets have shape {pts.shape}; expected (P >= 1, 3) [m]")
    lo = np.array(model.lowerPositionLimit, dtype=float)
    hi = np.array(model.upperPositionLimit, dtype=float)
    lo = np.where(np.isfinite(lo) & (np.abs(lo) < 1e6), lo, -np.inf)
    hi = np.where(np.isfinite(hi) & (np.abs(hi) < 1e6), hi, np.inf)
    middle = pin.neutral(model)
    both = np.isfinite(lo) & np.isfinite(hi)
    middle[both] = 0.5 * (lo[both] + hi[both])
    seed = middle if q_seed is None else configuration(model, q_seed)
    seeds = [seed] if q_seed is None else [seed, middle]
    seeds.extend(_spread_seeds(model, lo, hi, n_extra_seeds))
    n = pts.shape[0]
    qs = np.empty((n, model.nq))
    ok = np.zeros(n, dtype=bool)
    res = np.empty(n)
    solved_pts = np.empty((n, 3))
    solved_q = np.empty((n, model.nq))
    n_solved = 0
    slack = 1e-9
    for k, target in enumerate(pts):
        starts = []
        if n_solved:
            d = np.einsum("ij,ij->i", solved_pts[:n_solved] - target, solved_pts[:n_solved] - target)
            starts.append(solved_q[int(np.argmin(d))])
        starts.extend(seeds)
        best_q, best_err = None, np.inf
        for start in starts:
            q, err = _clik(model, data, fid, target, start, lo, hi, opts)
            if err < best_err:
                best_q, best_err = q, err
            if err < opts.tol:
                break
        qs[k], res[k] = best_q, best_err
        within = bool(np.all(best_q >= lo - slack) and np.all(best_q <= hi + slack))
        ok[k] = best_err < opts.tol and within
        if ok[k]:
            solved_pts[n_solved], solved_q[n_solved] = target, best_q
            n_solved += 1
    return IkResult(configurations=qs, success=ok, residual=res, points=pts)
