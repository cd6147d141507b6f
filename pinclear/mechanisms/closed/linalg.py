"""Small linear-algebra helpers for rank-deficient closure equations."""

from __future__ import annotations

import numpy as np

__all__ = ["DEFAULT_FLOOR", "clamped_pinv", "numerical_rank"]

#: Smallest kept singular value relative to the largest: inverses are clamped at
#: ``1 / (DEFAULT_FLOOR * sigma_max)`` so errors stay finite at a singularity.
DEFAULT_FLOOR = 1e-10


def numerical_rank(a: np.ndarray, rtol: float = 1e-9) -> int:
    """Rank of ``a``: singular values above ``rtol * sigma_max``."""
    if a.size == 0:
        return 0
    s = np.linalg.svd(a, compute_uv=False)
    return int(np.count_nonzero(s > rtol * max(s[0], 1e-300)))


def clamped_pinv(a: np.ndarray, rank: int, floor: float = DEFAULT_FLOOR) -> tuple[np.ndarray, float]:
    """Pseudo-inverse keeping the ``rank`` largest singular values, inverses clamped.

    Singular values beyond ``rank`` (structural zeros, e.g. the out-of-plane rows of
    a planar loop) are dropped; the kept ones are inverted as
    ``1 / max(sigma, floor * sigma_max)``, so near a singularity the gain is large but
    finite and exactly at it the singular direction is still amplified (never dropped).

    Returns:
        ``(pinv, ratio)`` with ``ratio = sigma_rank / sigma_max`` (1 for rank 0).
    """
    m, n = a.shape
    if rank == 0 or a.size == 0:
        return np.zeros((n, m)), 1.0
    u, s, vt = np.linalg.svd(a, full_matrices=False)
    s_max = max(s[0], 1e-300)
    kept = np.maximum(s[:rank], floor * s_max)
    pinv = (vt[:rank].T / kept) @ u[:, :rank].T
    return pinv, float(s[rank - 1] / s_max)
