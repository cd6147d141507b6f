"""Exact second derivatives of the clearance errors at ``y = 0``, from products of exponentials.

A frame's placement is a product, along its path from the root, of the nominal
placements and of exponentials of small motions: a joint's own motion (a passive
joint's re-closure ``d theta``, an actuator error ``dq``) and the clearance insertion
``align exp([dr; dt]) align^T`` after it. Moved to the world frame,

    T(z) T(0)^-1 = exp(Z_1) exp(Z_2) ... exp(Z_K),   Z_g = sum_{c in g} z_c A_c,

with ``A_c`` the 4x4 world twist of coordinate ``c`` and the groups ``g`` in path order
(a joint's motion before its insertion, parents before children). Its second
derivative at ``z = 0`` is ``A_c A_d`` when ``c``'s group comes first, ``A_d A_c`` when
``d``'s does, and ``(A_c A_d + A_d A_c) / 2`` within one group, exactly. A point moves
by ``(T T0^-1 - I) p``; a rotation ``dR`` has ``log(dR) = vee(skew(dR - I))`` to second
order (``dR - I`` less its skew part is second order and symmetric).

Closed chains: the passive joints re-close the loop, ``B r(d theta, y) = 0`` (``B`` the
weighted constraint directions the re-closure solves), so by the implicit function
theorem ``d theta = A y + y^T Q y / 2`` with ``A = -C_t^-1 C_y`` and
``Q = -C_t^-1 (Z^T C_2 Z)``, ``Z = [A; I]``; the error with its residual compromise
``o = e + K r`` then has ``M = O_1 Z`` and ``H = Z^T O_2 Z + O_t Q``. No sampling and no
differences: these replace the ``m (m + 1) / 2`` re-closures of forward differences.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

__all__ = ["SecondOrder", "closed_second_order", "serial_second_order"]


@dataclass(frozen=True)
class SecondOrder:
    """First and second derivatives of the exact errors in the screw vector ``y``.

    Attributes:
        matrix: ``(6, d)`` first derivatives, paper order ``[dp_r; dp_t]``.
        hessians: ``(6, d, d)`` second derivatives, same rows.
        passive: ``(n_p, d)`` first derivatives of the passive joints (closed chains;
            ``(0, d)`` for serial arms).
        passive_hessians: ``(n_p, d, d)`` their second derivatives.
    """

    matrix: np.ndarray
    hessians: np.ndarray
    passive: np.ndarray
    passive_hessians: np.ndarray


def _hat(twists: np.ndarray) -> np.ndarray:
    """``(m, 4, 4)`` matrices of world twists ``(m, 6)`` in Pinocchio order ``[v; w]``."""
    v, w = twists[:, :3], twists[:, 3:]
    out = np.zeros((twists.shape[0], 4, 4))
    out[:, 0, 1], out[:, 0, 2], out[:, 1, 2] = -w[:, 2], w[:, 1], -w[:, 0]
    out[:, 1, 0], out[:, 2, 0], out[:, 2, 1] = w[:, 2], -w[:, 1], w[:, 0]
    out[:, :3, 3] = v
    return out


def _vee_skew(mats: np.ndarray) -> np.ndarray:
    """``vee`` of the skew part of ``(..., 3, 3)`` -> ``(..., 3)``."""
    return 0.5 * np.stack(
        [
            mats[..., 2, 1] - mats[..., 1, 2],
            mats[..., 0, 2] - mats[..., 2, 0],
            mats[..., 1, 0] - mats[..., 0, 1],
        ],
        axis=-1,
    )


def _product(hats: np.ndarray, order: np.ndarray, on_path: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First ``(m, 4, 4)`` and second ``(m, m, 4, 4)`` derivatives of ``prod exp(Z_g)``
    at 0 for the coordinates ``on_path`` (the others are zero), ``order`` their group key."""
    a = np.where(on_path[:, None, None], hats, 0.0)
    aa = np.einsum("cij,djk->cdik", a, a)  # A_c A_d
    ba = aa.transpose(1, 0, 2, 3)  # A_d A_c
    first = (order[:, None] < order[None, :])[:, :, None, None]
    same = (order[:, None] == order[None, :])[:, :, None, None]
    return a, np.where(same, 0.5 * (aa + ba), np.where(first, aa, ba))


@dataclass(frozen=True)
class _Frame:
    """A frame's derivatives: position and rotation log, and the rotation blocks."""

    pos1: np.ndarray  # (m, 3)
    pos2: np.ndarray  # (m, m, 3)
    rot1: np.ndarray  # (m, 3, 3)  dR first derivatives (skew)
    rot2: np.ndarray  # (m, m, 3, 3)

    @property
    def log1(self) -> np.ndarray:
        return _vee_skew(self.rot1)

    @property
    def log2(self) -> np.ndarray:
        return _vee_skew(self.rot2)


def _frame(model: pin.Model, data: pin.Data, fid: int, hats, order, owner) -> _Frame:
    support = np.isin(owner, np.asarray(model.supports[model.frames[fid].parentJoint]))
    a, s = _product(hats, order, support)
    p = np.append(data.oMf[fid].translation, 1.0)
    return _Frame(a[:, :3] @ p, s[..., :3, :] @ p, a[:, :3, :3], s[..., :3, :3])


def _motions(model: pin.Model, data: pin.Data, joint_ids) -> tuple[np.ndarray, ...]:
    """World twists ``(m, 6)`` (Pinocchio order), group keys and owners of 1-DoF joint
    motions (their spatial Jacobian columns)."""
    pin_world = pin.ReferenceFrame.WORLD
    twists = [
        np.array(pin.getJointJacobian(model, data, j, pin_world)[:, model.joints[j].idx_v]) for j in joint_ids
    ]
    ids = np.asarray(joint_ids, dtype=int)
    return np.array(twists).reshape(-1, 6), 2 * ids, ids


def _screws(data: pin.Data, joints) -> tuple[np.ndarray, ...]:
    """The same for the 6 screw coordinates ``[dr; dt]`` of each clearance joint: the
    insertion ``align exp align^T`` after that joint's motion (group key ``2 j + 1``)."""
    twists, owner = [], []
    for cj in joints:
        frame, ra = data.oMi[cj.joint_id], cj.align.rotation
        for k in range(6):
            axis = ra[:, k % 3]
            local = pin.Motion(np.zeros(3), axis) if k < 3 else pin.Motion(axis, np.zeros(3))
            twists.append(frame.act(local).vector)
            owner.append(cj.joint_id)
    ids = np.asarray(owner, dtype=int)
    return np.array(twists).reshape(-1, 6), 2 * ids + 1, ids


def _stack(*parts) -> tuple[np.ndarray, ...]:
    return tuple(np.concatenate([p[i] for p in parts]) for i in range(3))


def serial_second_order(model: pin.Model, data: pin.Data, q: np.ndarray, fid: int, joints) -> SecondOrder:
    """Exact derivatives of a serial arm's clearance error at frame ``fid`` (the screws of
    ``joints`` only: ``d = 6n``)."""
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    twists, order, owner = _screws(data, joints)
    fr = _frame(model, data, fid, _hat(twists), order, owner)
    matrix = np.concatenate([fr.log1.T, fr.pos1.T])
    hessians = np.concatenate([fr.log2.transpose(2, 0, 1), fr.pos2.transpose(2, 0, 1)])
    d = matrix.shape[1]
    return SecondOrder(matrix, hessians, np.zeros((0, d)), np.zeros((0, d, d)))


def _residual_derivatives(model, data, closures, hats, order, owner) -> tuple[np.ndarray, np.ndarray] | None:
    """``(k, m)`` and ``(k, m, m)`` derivatives of the stacked closure residuals
    ``[p_1 - p_2; log(R_1 R_2^T)]`` (their rows); None if a nominal loop is open."""
    first, second = [], []
    for cl in closures:
        f1, f2 = model.getFrameId(cl.frame1), model.getFrameId(cl.frame2)
        m1, m2 = data.oMf[f1], data.oMf[f2]
        gap = np.linalg.norm(m1.translation - m2.translation)
        if np.any(np.asarray(cl.rows) >= 3):  # the rotation rows: the frames must coincide
            gap += np.linalg.norm(pin.log3(m1.rotation @ m2.rotation.T))
        if gap > 1e-9:
            return None
        a, b = _frame(model, data, f1, hats, order, owner), _frame(model, data, f2, hats, order, owner)
        cross = np.einsum("cij,dkj->cdik", a.rot1, b.rot1)  # W1_c W2_d^T
        rot2 = a.rot2 + b.rot2.swapaxes(-1, -2) + cross + cross.transpose(1, 0, 2, 3)
        r1 = np.concatenate([a.pos1 - b.pos1, a.log1 - b.log1], axis=1)  # (m, 6)
        r2 = np.concatenate([a.pos2 - b.pos2, _vee_skew(rot2)], axis=2)  # (m, m, 6)
        first.append(r1[:, cl.rows].T)
        second.append(r2[:, :, cl.rows].transpose(2, 0, 1))
    return np.concatenate(first), np.concatenate(second)


def _solve(square: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """``square^-1 rhs`` (the pseudo-inverse where it is not square), as the re-closure does."""
    if square.shape[0] == square.shape[1]:
        return np.linalg.solve(square, rhs)
    return np.linalg.pinv(square, rcond=1e-12) @ rhs


def closed_second_order(
    mech, q: np.ndarray, joints, basis: np.ndarray, correction: np.ndarray
) -> SecondOrder | None:
    """Exact derivatives of a closed chain's re-closed error in ``y = [de_1 .. de_n, dq]``.

    Args:
        mech: The :class:`~pinclear.mechanisms.closed.chain.ClosedChain`.
        q: Its assembled nominal configuration.
        joints: The clearance joints (the screws' order).
        basis: ``(n_b, k)`` weighted constraint directions the passive joints close
            (rows of ``basis diag(weights)``).
        correction: ``(6, k)`` residual compromise on the end effector (Pinocchio order).

    Returns:
        The :class:`SecondOrder`, or None when the nominal loop is not closed.
    """
    model, data = mech.model, mech.data()
    pin.forwardKinematics(model, data, np.asarray(q, dtype=float))
    pin.updateFramePlacements(model, data)
    pin.computeJointJacobians(model, data, np.asarray(q, dtype=float))
    by_v = {model.joints[j].idx_v: j for j in range(1, model.njoints)}
    passive = [by_v[v] for v in mech.passive_v]
    active = [by_v[v] for v in mech.active_v]
    twists, order, owner = _stack(
        _motions(model, data, passive), _screws(data, joints), _motions(model, data, active)
    )
    hats, n_p = _hat(twists), len(passive)
    res = _residual_derivatives(model, data, mech.closures, hats, order, owner)
    if res is None:
        return None
    r1, r2 = res
    ee = _frame(model, data, mech.ee_id, hats, order, owner)
    out1 = np.concatenate([ee.pos1.T, ee.log1.T]) + correction @ r1
    out2 = np.concatenate([ee.pos2.transpose(2, 0, 1), ee.log2.transpose(2, 0, 1)]) + np.einsum(
        "ok,kcd->ocd", correction, r2
    )
    c1, c2 = basis @ r1, np.einsum("bk,kcd->bcd", basis, r2)
    d = twists.shape[0] - n_p
    a = -_solve(c1[:, :n_p], c1[:, n_p:])  # (n_p, d)
    z = np.concatenate([a, np.eye(d)])  # dz / dy
    qh = -_solve(c1[:, :n_p], np.einsum("ci,bcd,dj->bij", z, c2, z).reshape(c1.shape[0], -1)).reshape(
        n_p, d, d
    )
    matrix = out1 @ z
    hess = np.einsum("ci,ocd,dj->oij", z, out2, z) + np.einsum("op,pij->oij", out1[:, :n_p], qh)
    paper = np.r_[3:6, 0:3]
    return SecondOrder(matrix[paper], hess[paper], a, qh)
