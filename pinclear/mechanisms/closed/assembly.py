"""Closing the loops: assembly, inverse kinematics and the closed-chain Jacobian.

Closure residuals are written with base-frame axes at the (coinciding) frame
origins, Pinocchio order ``[linear; angular]``::

    r_k = S_k [p_1 - p_2; log3(R_1 R_2^T)]

(``S_k`` keeps the 3 linear rows of a point closure, all 6 of a frame closure), with
the constraint Jacobian ``C = S_k (J_1 - J_2)`` from ``LOCAL_WORLD_ALIGNED`` frame
Jacobians; this equals Pinocchio's ``RigidConstraintModel.jacobian`` up to the
rotation into the constraint frame (checked in the tests). Planar loops give
rank-deficient rows, so every solve is a least-squares one (SVD), never ``inv``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ...errors import BadConfigurationError, ClosedChainError
from .chain import ClosedChain
from .linalg import clamped_pinv, numerical_rank

__all__ = [
    "Assembly",
    "closed_kinematics",
    "assemble",
    "closure_jacobian",
    "closure_residual",
    "closure_weights",
    "ee_position",
    "generic_passive_rank",
    "inverse_kinematics",
    "pinocchio_residuals",
    "closed_positioning_jacobian",
]

#: Closure tolerance: residual norm [m, rad] below which a loop counts as closed.
CLOSE_TOL = 1e-10


@dataclass(frozen=True)
class Assembly:
    """An assembled configuration.

    Attributes:
        q: Full configuration ``(nq,)``.
        q_active: Active joint values ``(n_a,)`` [rad or m].
        residual: Norm of the closure residual [m and rad mixed].
        iterations: Newton iterations used.
    """

    q: np.ndarray = field(repr=False)
    q_active: np.ndarray
    residual: float
    iterations: int


def closed_kinematics(mech: ClosedChain, data: pin.Data, q: np.ndarray, jacobians: bool = True) -> None:
    pin.forwardKinematics(mech.model, data, q)
    pin.updateFramePlacements(mech.model, data)
    if jacobians:
        pin.computeJointJacobians(mech.model, data, q)


def closure_residual(mech: ClosedChain, data: pin.Data, q: np.ndarray | None = None) -> np.ndarray:
    """Stacked closure residuals ``(n_constraints,)``; runs kinematics when ``q`` is given."""
    model = mech.model
    if q is not None:
        closed_kinematics(mech, data, q, jacobians=False)
    out = []
    for c in mech.closures:
        m1 = data.oMf[model.getFrameId(c.frame1)]
        m2 = data.oMf[model.getFrameId(c.frame2)]
        r = np.concatenate([m1.translation - m2.translation, pin.log3(m1.rotation @ m2.rotation.T)])
        out.append(r[c.rows])
    return np.concatenate(out)


def frame_jacobian(mech: ClosedChain, data: pin.Data, frame: str | int) -> np.ndarray:
    """``(6, nv)`` ``LOCAL_WORLD_ALIGNED`` Jacobian of a frame (after :func:`closed_kinematics`)."""
    fid = frame if isinstance(frame, int) else mech.model.getFrameId(frame)
    return pin.getFrameJacobian(mech.model, data, fid, pin.LOCAL_WORLD_ALIGNED)


def closure_jacobian(mech: ClosedChain, data: pin.Data, q: np.ndarray | None = None) -> np.ndarray:
    """Constraint Jacobian ``(n_constraints, nv)`` of :func:`closure_residual`."""
    if q is not None:
        closed_kinematics(mech, data, q)
    rows = []
    for c in mech.closures:
        rows.append((frame_jacobian(mech, data, c.frame1) - frame_jacobian(mech, data, c.frame2))[c.rows])
    return np.vstack(rows)


def pinocchio_residuals(mech: ClosedChain, data: pin.Data, q: np.ndarray) -> list[np.ndarray]:
    """Per closure, Pinocchio's own residual (``log6(c1Mc2)`` or its translation).

    Computed with ``RigidConstraintModel.calc``, independently of
    :func:`closure_residual` (used to report and to cross-check).
    """
    closed_kinematics(mech, data, q)
    out = []
    for cm in mech.constraint_models():
        cd = cm.createData()
        cm.calc(mech.model, data, cd)
        if cm.type == pin.ContactType.CONTACT_3D:
            out.append(np.array(cd.c1Mc2.translation))
        else:
            out.append(np.array(pin.log6(cd.c1Mc2).vector))
    return out


def ee_position(mech: ClosedChain, data: pin.Data, q: np.ndarray | None = None) -> np.ndarray:
    """End-effector origin ``(3,)`` in the base frame [m]."""
    if q is not None:
        closed_kinematics(mech, data, q, jacobians=False)
    return np.array(data.oMf[mech.ee_id].translation)


def _check_active(mech: ClosedChain, q_active) -> np.ndarray:
    qa = np.asarray(q_active, dtype=float).ravel()
    if qa.shape != (len(mech.active),) or not np.all(np.isfinite(qa)):
        raise BadConfigurationError(
            f"active joint values {qa.tolist()} must be {len(mech.active)} finite numbers, one per "
            f"active joint {list(mech.active)} [rad or m]"
        )
    return qa


def _newton(mech, data, q, free_v, extra=None, tol=CLOSE_TOL, max_iter=60, max_step=0.5):
    """Least-squares Newton on the velocity indices ``free_v``; returns (q, |r|, iters)."""
    model = mech.model
    best = (np.inf, q.copy())
    it = 0
    for it in range(1, max_iter + 1):
        closed_kinematics(mech, data, q)
        r = closure_residual(mech, data)
        jac = closure_jacobian(mech, data)
        if extra is not None:
            r2, j2 = extra(data)
            r, jac = np.concatenate([r, r2]), np.vstack([jac, j2])
        norm = float(np.linalg.norm(r))
        if norm < best[0]:
            best = (norm, q.copy())
        if norm < tol:
            return q, norm, it
        a = jac[:, free_v]
        step = -np.linalg.lstsq(a, r, rcond=1e-12)[0]
        big = np.max(np.abs(step)) if step.size else 0.0
        if big > max_step:
            step *= max_step / big
        dv = np.zeros(model.nv)
        dv[free_v] = step
        q = pin.integrate(model, q, dv)
        if big < 1e-15:
            break
    return best[1], best[0], it


def assemble(
    mech: ClosedChain,
    q_active: Sequence[float] | np.ndarray,
    *,
    data: pin.Data | None = None,
    q0: np.ndarray | None = None,
    tol: float = CLOSE_TOL,
    max_iter: int = 60,
) -> Assembly:
    """Close the loops for given active joint values (Newton on the passive joints).

    Args:
        mech: The mechanism.
        q_active: Active joint values ``(n_a,)`` in [rad] or [m], actuator order.
        data: Scratch data (default: a new one).
        q0: Initial guess ``(nq,)`` selecting the assembly mode (default:
            ``mech.q_reference``).
        tol: Residual norm that counts as closed.

    Raises:
        ClosedChainError: the loops cannot be closed; the message says how far the
            closest configuration found is from closing.
    """
    qa = _check_active(mech, q_active)
    data = data or mech.data()
    q = np.array(mech.q_reference if q0 is None else q0, dtype=float)
    q[mech.active_q] = qa
    q, norm, it = _newton(mech, data, q, mech.passive_v, tol=tol, max_iter=max_iter)
    if norm >= tol:
        raise ClosedChainError(
            f'mechanism "{mech.name}" cannot be assembled with active joints '
            f"{dict(zip(mech.active, qa.round(6).tolist(), strict=True))}: "
            f"the closest configuration found leaves the loops open by {_gap(mech, data, q)} "
            f"(tolerance {tol:g}); the actuators are outside the assembly region or the initial "
            "guess is in another assembly mode"
        )
    return Assembly(q=q, q_active=qa, residual=norm, iterations=it)


def _gap(mech, data, q) -> str:
    r = closure_residual(mech, data, q)
    parts, k = [], 0
    for c in mech.closures:
        rk = r[k : k + len(c.rows)]
        k += len(c.rows)
        txt = f"{np.linalg.norm(rk[:3]):.3g} m"
        if c.kind == "frame":
            txt += f" and {np.linalg.norm(rk[3:]):.3g} rad"
        parts.append(f'{txt} at closure "{c.name}"')
    return "; ".join(parts)


def inverse_kinematics(
    mech: ClosedChain,
    point: Sequence[float] | np.ndarray,
    *,
    data: pin.Data | None = None,
    q0: np.ndarray | None = None,
    tol: float = CLOSE_TOL,
    max_iter: int = 60,
) -> Assembly:
    """Assembled configuration placing the end effector's task coordinates at ``point``.

    Args:
        point: Task coordinates ``(n_task,)`` [m] (``(x, y)`` for the 5R).
        q0: Initial guess selecting working and assembly modes (default reference).

    Raises:
        ClosedChainError: the point is out of reach (the message gives the distance).
    """
    target = np.asarray(point, dtype=float).ravel()
    task = list(mech.task)
    if target.shape != (len(task),) or not np.all(np.isfinite(target)):
        raise BadConfigurationError(
            f"end-effector point {target.tolist()} must be {len(task)} finite numbers "
            f"({[('x', 'y', 'z')[t] for t in task]}) [m]"
        )
    data = data or mech.data()
    q = np.array(mech.q_reference if q0 is None else q0, dtype=float)

    def extra(d):
        p = d.oMf[mech.ee_id].translation[task] - target
        j = frame_jacobian(mech, d, mech.ee_id)[task]
        return p, j

    q, norm, it = _newton(mech, data, q, np.arange(mech.model.nv), extra=extra, tol=tol, max_iter=max_iter)
    if norm >= tol:
        p = ee_position(mech, data, q)[task]
        raise ClosedChainError(
            f'point {target.tolist()} is out of reach of mechanism "{mech.name}" (in the working '
            f"mode of the initial guess): the closest assembled configuration found stops "
            f"{np.linalg.norm(p - target):.3g} m away, loops open by {_gap(mech, data, q)}"
        )
    return Assembly(q=q, q_active=q[mech.active_q].copy(), residual=norm, iterations=it)


def characteristic_length(mech: ClosedChain) -> float:
    """Mean non-zero joint-placement length of the tree [m] (scales angular rows)."""
    lengths = [np.linalg.norm(p.translation) for p in mech.model.jointPlacements[1:]]
    lengths += [np.linalg.norm(f.placement.translation) for f in mech.model.frames]
    lengths = [v for v in lengths if v > 1e-9]
    return float(np.mean(lengths)) if lengths else 1.0


def closure_weights(mech: ClosedChain) -> np.ndarray:
    """Row weights ``(n_constraints,)``: 1 on linear rows, the characteristic length on
    angular rows, so least squares compares metres with metres."""
    lc = characteristic_length(mech)
    return np.concatenate([np.r_[1.0, 1.0, 1.0, lc, lc, lc][c.rows] for c in mech.closures])


def generic_passive_rank(mech: ClosedChain) -> int:
    """Rank of the passive constraint Jacobian at the reference configuration.

    This is the rank the closure equations have away from singularities; singular
    values beyond it are structural zeros (e.g. the out-of-plane rows of a planar
    loop), the ones within it are clamped, never dropped, near a type II singularity.
    """
    c = closure_jacobian(mech, mech.data(), mech.q_reference) * closure_weights(mech)[:, None]
    return numerical_rank(c[:, mech.passive_v])


def closed_positioning_jacobian(
    mech: ClosedChain,
    data: pin.Data,
    q: np.ndarray,
    *,
    rank: int | None = None,
) -> tuple[np.ndarray, float]:
    """Closed-chain positioning Jacobian ``dx_task / dq_active`` at an assembled ``q``.

    ``dq_p = -C_p^+ C_a dq_a`` (clamped pseudo-inverse), ``dx = J_a dq_a + J_p dq_p``
    restricted to the task coordinates.

    Returns:
        ``(J (n_task, n_a), ratio)``, ``ratio = sigma_min / sigma_max`` of ``C_p``
        (small near a type II singularity).
    """
    closed_kinematics(mech, data, q)
    c = closure_jacobian(mech, data) * closure_weights(mech)[:, None]
    j = frame_jacobian(mech, data, mech.ee_id)[list(mech.task)]
    pa, pp = mech.active_v, mech.passive_v
    rank = generic_passive_rank(mech) if rank is None else rank
    x, ratio = clamped_pinv(c[:, pp], rank)
    return j[:, pa] - j[:, pp] @ x @ c[:, pa], ratio
