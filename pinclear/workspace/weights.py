"""The joint-to-task volume factor of joint-space samples (CONVENTIONS section 7)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..mechanisms.serial.propagation import configuration, frame_id

__all__ = ["joint_space_weights", "volume_factor"]


def volume_factor(jacobian: np.ndarray) -> float:
    """How a joint-space volume element maps to task space.

    ``|det J|`` for a square ``(3, 3)`` Jacobian, ``sqrt(det(J J^T))`` for a redundant
    ``(3, n > 3)`` one (the product of its singular values). Arms with fewer than three
    degrees of freedom map onto a lower-dimensional set: the product of their
    singular values measures that set's (area or length) element.
    """
    s = np.linalg.svd(np.asarray(jacobian, dtype=float), compute_uv=False)
    return float(np.prod(s))


def joint_space_weights(
    model: pin.Model, data: pin.Data | None, frame, qs: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Volume factors ``(P,)`` and frame positions ``(P, 3)`` at configurations ``qs``.

    Multiply the joint-space quadrature weights by the factors to average over
    task-space volume.
    """
    data = model.createData() if data is None else data
    fid = frame_id(model, frame)
    qs = np.atleast_2d(np.asarray(qs, dtype=float))
    factors = np.empty(qs.shape[0])
    points = np.empty((qs.shape[0], 3))
    for k, q in enumerate(qs):
        qq = configuration(model, q)
        jac = pin.computeFrameJacobian(model, data, qq, fid, pin.LOCAL_WORLD_ALIGNED)
        factors[k] = volume_factor(jac[:3])
        pin.updateFramePlacement(model, data, fid)
        points[k] = data.oMf[fid].translation
    return factors, points
