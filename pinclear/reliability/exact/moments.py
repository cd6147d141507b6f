"""The conditional moments of a batch of poses as linear maps of shared features.

At a conditioning point with features ``f1`` (first order) and ``f2`` (second order), a
pose's conditional mean is ``f1 @ mcs + mean0`` and its conditional covariance
``f2 @ ccs + cov0``; the random contact model (:class:`.batch._Moments`) and the loaded
one (:class:`.batch_loaded.LoadedMoments`) differ only in how they build the
coefficients and the features.
"""

from __future__ import annotations

import numpy as np

__all__ = ["StackedMoments"]


class StackedMoments:
    """Evaluation of stacked moment coefficients at shared features.

    A subclass sets ``mean0`` ``(P, 3)``, ``cov0`` ``(P, 9)``, ``mcs`` ``(F1, 3 P)`` and
    ``ccs`` ``(F2, 9 P)`` (pose-major columns) and defines ``features(a)``.
    """

    mean0: np.ndarray
    cov0: np.ndarray
    mcs: np.ndarray
    ccs: np.ndarray

    def at(self, feats, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(M * len(poses), 3)`` means and ``(..., 3, 3)`` covariances, point-major."""
        f1, f2 = feats
        cols3 = (poses[:, None] * 3 + np.arange(3)).ravel()
        cols9 = (poses[:, None] * 9 + np.arange(9)).ravel()
        mean = (f1 @ self.mcs[:, cols3]).reshape(-1, poses.size, 3) + self.mean0[poses]
        cov = (f2 @ self.ccs[:, cols9]).reshape(-1, poses.size, 9) + self.cov0[poses]
        return mean.reshape(-1, 3), cov.reshape(-1, 3, 3)
