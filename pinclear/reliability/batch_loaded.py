"""Monte Carlo failure counts of many loaded-contact poses on common random numbers.

Under the loaded contact model (CONVENTIONS 9) each pose orients its clearances by its
own load, so the poses share no screw draw (:mod:`.batch` refuses them). They share the
normals, though, and each pose's error is linear in one set of *features* of a sample,
per joint ``j``: the sizes ``Bxy, bxy, Bz, bz``, the products ``Bxy cos g, Bxy sin g,
bxy cos g, bxy sin g`` with the joint's random angle ``g`` (for a radial component that
is light at some pose) and ``Bz sigma, bz sigma`` with a random sign ``sigma`` (for an
axial component light at some pose; one sign normal per such component, shared by the
poses where it is light), and the actuator errors. A loaded component's coefficient is
its fixed direction's column (``cos a b_x + sin a b_y``, or ``s b_z``), a light one's
the plain columns. So all poses are one matrix product per block of samples, as for the
random model's linear kernel; the counts are exact for the loaded model (not an
approximation) and each pose's count has its own binomial law.
"""

from __future__ import annotations

import time

import numpy as np

from .._validate import integer, resolve_seed
from ..errors import ReliabilityError

__all__ = ["loaded_failure_counts", "loaded_model_differs"]

#: Elements of the per-block error array (memory bound, ~32 MB of float64).
_ELEMENTS = 4_000_000


def _coefficients(states):
    """``(D, 3P)`` coefficients of the features, and the layout the features need."""
    res = states[0].clearances
    n, na = res.n_joints, len(res.actuated_names)
    keys = sorted({(int(j), int(c)) for ls in states for j, c in ls.contact.sign_components})
    slot = {key: k for k, key in enumerate(keys)}
    # features: per joint [Bxy, Bxy c, Bxy s, bxy, bxy c, bxy s, Bz, bz] (8 n), then
    # Bz sigma / bz sigma per sign key, then the actuator errors
    d = 8 * n + len(keys) + na
    coef = np.zeros((d, 3 * len(states)))
    for p, ls in enumerate(states):
        c = ls.contact
        b = ls.rows.reshape(3, n, 6)  # (3, n, 6)
        cols = slice(3 * p, 3 * p + 3)
        for j in range(n):
            for first, ang, x in ((0, c.tilt_angle[j], 0), (3, c.shift_angle[j], 3)):
                bx, by = b[:, j, x], b[:, j, x + 1]
                if np.isnan(ang):
                    coef[8 * j + first + 1, cols] = bx
                    coef[8 * j + first + 2, cols] = by
                else:
                    coef[8 * j + first, cols] = np.cos(ang) * bx + np.sin(ang) * by
            for k, sign in ((6, c.rot_sign[j]), (7, c.axial_sign[j])):
                if sign != 0.0:
                    coef[8 * j + k, cols] = sign * b[:, j, 2 if k == 6 else 5]
        for (j, comp), _ in zip(c.sign_components, range(c.n_sign), strict=True):
            col = 2 if int(comp) == 0 else 5
            coef[8 * n + slot[(int(j), int(comp))], cols] = b[:, int(j), col]
        if na:
            coef[8 * n + len(keys) :, cols] = ls.actuator_rows.T
    return coef, keys


def _features(res, u: np.ndarray, keys, base: int) -> np.ndarray:
    n = res.n_joints
    par = res.parameters(u[:, : 5 * n])  # (N, n, 5): Bz, Bxy, g, bxy, bz
    bz_r, bxy_r, g, bxy_t, bz_t = (par[..., k] for k in range(5))
    c, s = np.cos(g), np.sin(g)
    z = np.stack([bxy_r, bxy_r * c, bxy_r * s, bxy_t, bxy_t * c, bxy_t * s, bz_r, bz_t], axis=2)
    parts = [z.reshape(u.shape[0], 8 * n)]
    if keys:
        sigma = np.where(u[:, base : base + len(keys)] >= 0.0, 1.0, -1.0)
        sizes = np.column_stack([bz_r[:, j] if comp == 0 else bz_t[:, j] for j, comp in keys])
        parts.append(sigma * sizes)
    if len(res.actuated_names):
        parts.append(res.actuator_errors(u[:, :base]))
    return np.hstack(parts)


def loaded_model_differs(ls, first, *, sigma_q: bool = True) -> bool:
    """Whether the limit state ``ls`` is not under loaded contact, or differs from ``first``
    in its clearance model (means, covariance and, with ``sigma_q``, the joint-angle
    noise), ``e_max`` or component (their directions and random signs may differ)."""
    c, res = getattr(ls, "clearances", None), first.clearances
    return (
        c is None
        or c.contact is None
        or ls.e_max != first.e_max
        or ls.component != first.component
        or not np.array_equal(c.means, res.means)
        or not np.array_equal(c.cov, res.cov)
        or (sigma_q and not np.array_equal(c.sigma_q, res.sigma_q))
    )


def loaded_failure_counts(
    states, *, n_samples: int = 100_000, seed: int | None = 0, dtype=np.float32, progress=None
):
    """Failure counts of loaded poses on common random numbers (see the module):
    a :class:`~pinclear.reliability.batch.BatchCounts` (kernel ``"loaded-linear"``).

    Raises:
        ReliabilityError: a pose without loaded contact, or poses of different
            clearance models, ``e_max`` or component.
    """
    from .batch import BatchCounts

    n_samples = integer("n_samples", n_samples)
    first = states[0]
    res = first.clearances
    for k, ls in enumerate(states):
        if loaded_model_differs(ls, first, sigma_q=False):
            raise ReliabilityError(
                f"limit state {k}: the loaded batch needs loaded-contact poses of one clearance model, "
                "e_max and component"
            )
    gen, seed_used = resolve_seed(seed, None)
    start = time.perf_counter()
    dt = np.dtype(dtype)
    coef, keys = _coefficients(states)
    coef = coef.astype(dt)
    base = 5 * res.n_joints + len(res.actuated_names)
    npose = len(states)
    block = max(256, min(8192, _ELEMENTS // (3 * npose)))
    e2 = first.e_max**2
    counts, sizes = [], []
    done = 0
    while done < n_samples:
        k = min(block, n_samples - done)
        u = gen.standard_normal((k, base + len(keys)))
        err = (_features(res, u, keys, base).astype(dt) @ coef).reshape(k, npose, 3)
        counts.append(np.count_nonzero(np.einsum("kpi,kpi->kp", err, err) > e2, axis=0))
        sizes.append(k)
        done += k
        if progress is not None:
            progress(done)
    batch = np.stack(counts)
    return BatchCounts(
        failures=batch.sum(axis=0),
        n_samples=n_samples,
        batch_failures=batch,
        batch_sizes=np.array(sizes, dtype=float),
        seed=seed_used,
        dtype=dt.name,
        kernel="loaded-linear",
        seconds=time.perf_counter() - start,
        e_max=first.e_max,
        component=first.component,
    )
