"""Loaded-contact poses in the batched exact method (:mod:`.batch`): their conditional moments.

Under the loaded contact model (CONVENTIONS 9) a pose's error given its conditioning
normals (the random angles of its lightly loaded radial components and the random
signs of its lightly loaded axial ones, :class:`pinclear.loads.LoadedLimitState`) is
Gaussian with

    mean = m0 + sum_l m_l (c_l b0_l + s_l b1_l) + sum_k sign(a_k) d_k
    cov  = C0 + sum_l sd_l^2 (c_l b0_l + s_l b1_l)(c_l b0_l + s_l b1_l)^T

(``c_l, s_l = cos g_j, sin g_j`` of the light component's joint). Which components are
light differs between poses, so the batch's conditioning dimensions are the union over
its poses: one angle normal per joint light at some pose, one sign normal per (joint,
axial component) light at some pose, with zero coefficients at the poses where the
component is loaded. The features ``[c, s, sign]`` and ``[c^2, s^2, c s]`` are then
shared by all poses, as for the random model, and the shared-point estimator of
:mod:`.batch` runs unchanged on them (each pose's ``p_f`` has its own law: a shared
normal drives the same component at every pose where it is light, which leaves every
pose's estimate unbiased). With no light component at any pose the tails are exact in
one batched call (no points).
"""

from __future__ import annotations

import numpy as np

from .moments import StackedMoments

__all__ = ["LoadedMoments", "is_loaded"]


def is_loaded(states) -> bool:
    """Whether the poses are loaded-contact limit states."""
    return any(getattr(ls.clearances, "contact", None) is not None for ls in states)


class LoadedMoments(StackedMoments):
    """Conditional means and covariances of loaded poses at shared conditioning points
    (the interface of :class:`.batch._Moments`)."""

    def __init__(self, states):
        res = states[0].clearances
        self.means, self.cov_ = res.means, res.cov
        self.n_poses = P = len(states)
        ang = sorted({int(j) for ls in states for j in np.flatnonzero(ls.contact.random_angle)})
        signs = sorted({(int(j), int(c)) for ls in states for j, c in ls.contact.sign_components})
        self.angle_joints = np.array(ang, dtype=int)
        slot = {j: k for k, j in enumerate(ang)}
        sslot = {key: k for k, key in enumerate(signs)}
        nu, ns = len(ang), len(signs)
        self.n_angles, self.n_signs = nu, ns
        self.mean0 = np.zeros((P, 3))
        self.cov0 = np.zeros((P, 9))
        mcs = np.zeros((2 * nu + ns, P, 3))
        ccs = np.zeros((3 * nu, P, 9))
        for p, ls in enumerate(states):
            mean0, cov0, idx, b0, b1, mr, sdr, sign_cols = ls._pieces
            self.mean0[p] = mean0
            self.cov0[p] = cov0.reshape(9)
            joints = ls._layout[0]
            for l_, k in enumerate(idx):
                s = slot[int(joints[k])]
                mcs[s, p] += mr[l_] * b0[l_]
                mcs[nu + s, p] += mr[l_] * b1[l_]
                w = sdr[l_] ** 2
                ccs[s, p] += w * np.outer(b0[l_], b0[l_]).ravel()
                ccs[nu + s, p] += w * np.outer(b1[l_], b1[l_]).ravel()
                ccs[2 * nu + s, p] += w * (np.outer(b0[l_], b1[l_]) + np.outer(b1[l_], b0[l_])).ravel()
            for (j, c), col in zip(ls.contact.sign_components, sign_cols, strict=True):
                mcs[2 * nu + sslot[(int(j), int(c))], p] += col
        self.mcs = mcs.reshape(mcs.shape[0], 3 * P)
        self.ccs = ccs.reshape(ccs.shape[0], 9 * P)

    @property
    def n_dims(self) -> int:
        """Conditioning normals of the batch (angles, then signs)."""
        return self.n_angles + self.n_signs

    def features(self, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        nu = self.n_angles
        j = self.angle_joints
        g = self.means[j, 2] * (1.0 + self.cov_[j] * a[:, :nu])
        c, s = np.cos(g), np.sin(g)
        sgn = np.where(a[:, nu:] >= 0.0, 1.0, -1.0)
        return np.concatenate([c, s, sgn], axis=1), np.concatenate([c * c, s * s, c * s], axis=1)
