"""Randomised QMC for the exact method: Sobol' points scrambled per replicate, the flat strata store."""

from __future__ import annotations

import warnings

import numpy as np
from scipy.stats import qmc

__all__ = ["Strata", "Uniforms", "next_size"]

_BITS = 30
#: Rows scrambled per block (bounds the ``(rows, bits, R, dim)`` temporary to ~5 MB).
_SCRAMBLE_ROWS = 256


class Uniforms:
    """Uniforms for ``R`` independent replicates of ``K`` strata in ``dim`` dimensions.

    ``sampler="sobol"``: one unscrambled ``dim``-dimensional Sobol' base sequence
    (scipy), randomised independently for every replicate *and* stratum by a random
    linear matrix scramble and a digital shift (the randomisation of
    ``scipy.stats.qmc.Sobol(scramble=True)``, vectorised) and a uniform jitter inside
    the last binary cell, so that every point is exactly uniform and the strata of a
    replicate are independent. Every stratum uses the first ``dim`` Sobol' dimensions
    (the best-distributed ones), and only the points asked for are scrambled, so the
    cost is proportional to the points, not to ``K`` (a 7-angle arm has ~70 strata:
    a ``K dim``-dimensional sequence and its scramble tables cost 0.3 s to set up).
    Rows ``lo:hi`` of a stratum always return the same replicate points.
    ``sampler="random"``: pseudo-random uniforms.
    """

    def __init__(self, dim, n_blocks, n_rep, sampler, gen, max_rows=2**20):
        self.sampler = sampler
        self.gen = gen
        self.n_rep = n_rep
        self.base_dim = dim
        if sampler == "sobol":
            self.engine = qmc.Sobol(dim, scramble=False, bits=_BITS)
            self.base = np.empty((0, dim), dtype=np.int32)
            # only the leading digits that the sequence can resolve are scrambled
            self.bits = min(_BITS, max(20, int(max_rows).bit_length() + 1))
            bit = np.int64(1) << np.arange(self.bits, dtype=np.int64)
            low = gen.integers(0, 2**self.bits, size=(self.bits, n_rep, n_blocks, dim), dtype=np.int64)
            # masks[k, b]: the image of input bit b in stratum k (bit b and random lower
            # bits), int32 (bits <= 30) and stratum-major: one gather per call
            masks = bit[:, None, None, None] | (low & (bit - 1)[:, None, None, None])
            self.masks = np.ascontiguousarray(np.moveaxis(masks, 2, 0).astype(np.int32))
            shift = gen.integers(0, 2**self.bits, size=(n_rep, n_blocks, dim), dtype=np.int64)
            self.shift = np.ascontiguousarray(np.moveaxis(shift, 1, 0).astype(np.int32))
            self.bit_index = np.arange(self.bits, dtype=np.int32)[None, :, None]

    def _base_rows(self, hi: int) -> None:
        if hi > self.base.shape[0]:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # balance warning
                new = self.engine.random(hi - self.base.shape[0])
            ints = (np.rint(new * 2.0**_BITS).astype(np.int64) >> (_BITS - self.bits)).astype(np.int32)
            self.base = np.concatenate([self.base, ints])

    def rows(self, blocks, los, his) -> np.ndarray:
        """Rows ``los[j]:his[j]`` of stratum ``blocks[j]`` of every replicate, stacked as
        ``(R * (his[j] - los[j]), dim)`` per stratum (replicate-major) and concatenated."""
        sizes = [hi - lo for lo, hi in zip(los, his, strict=True)]
        if self.sampler != "sobol":
            return np.concatenate([self.gen.random((self.n_rep * m, self.base_dim)) for m in sizes])
        self._base_rows(max(his))
        idx = np.concatenate([np.arange(lo, hi) for lo, hi in zip(los, his, strict=True)])
        comp = np.repeat(np.asarray(blocks, dtype=np.int64), sizes)
        y = np.empty((idx.size, self.n_rep, self.base_dim), dtype=np.int32)  # (M, R, dim)
        for lo in range(0, idx.size, _SCRAMBLE_ROWS):
            rows = slice(lo, lo + _SCRAMBLE_ROWS)
            neg = -((self.base[idx[rows]][:, None, :] >> self.bit_index) & 1)  # (m, bits, dim)
            images = self.masks[comp[rows]] & neg[:, :, None, :]  # (m, bits, R, dim)
            y[rows] = np.bitwise_xor.reduce(images, axis=1) ^ self.shift[comp[rows]]
        y = y.transpose(1, 0, 2)  # (R, M, dim)
        y = (y + self.gen.random(y.shape)) * 2.0**-self.bits
        # replicate-major within each stratum
        ends = np.cumsum(sizes)
        return np.concatenate(
            [y[:, e - m : e].reshape(-1, self.base_dim) for m, e in zip(sizes, ends, strict=True)]
        )


class Strata:
    """Angle samples of the main estimate, by replicate and mixture component.

    Flat storage (memory proportional to the points): the points are appended in
    batches; in a batch, component ``k`` contributes ``d_k`` points per replicate,
    replicate-major. ``counts[k]`` is the number of points of component ``k`` in
    each replicate, ``group = r * K + k`` labels every point.
    """

    def __init__(self, n_rep: int, n_comp: int, dim: int):
        self.n_rep, self.n_comp = n_rep, n_comp
        self.counts = np.zeros(n_comp, dtype=np.int64)
        self.a = np.empty((0, dim))
        self.log_w = np.empty(0)  # log(phi / q)
        self.log_tail = np.empty(0)  # log conditional tails (saddle-point or exact)
        self.group = np.empty(0, dtype=np.int64)
        self._first = np.empty((0, n_comp), dtype=np.int64)  # per batch: first rank of k
        self._size = np.empty((0, n_comp), dtype=np.int64)  # per batch: d_k
        self._offset = np.empty((0, n_comp), dtype=np.int64)  # flat start of k's points

    def add(self, comps, adds, a, log_w, log_tail) -> None:
        """Append a batch: ``adds[j]`` points per replicate of component ``comps[j]``."""
        first = self.counts.copy()
        size = np.zeros(self.n_comp, dtype=np.int64)
        offset = np.zeros(self.n_comp, dtype=np.int64)
        start = self.log_w.size
        groups = []
        rep = np.arange(self.n_rep, dtype=np.int64)
        for k, d in zip(comps, adds, strict=True):
            size[k], offset[k] = d, start
            start += self.n_rep * d
            groups.append(np.repeat(rep * self.n_comp + k, d))
        self.counts += size
        self.a = np.concatenate([self.a, a])
        self.log_w = np.concatenate([self.log_w, log_w])
        self.log_tail = np.concatenate([self.log_tail, log_tail])
        self.group = np.concatenate([self.group, *groups])
        self._first = np.vstack([self._first, first])
        self._size = np.vstack([self._size, size])
        self._offset = np.vstack([self._offset, offset])

    def positions(self, r, k, i) -> np.ndarray:
        """Flat positions of the ``i``-th point of component ``k`` in replicate ``r``."""
        first = self._first[:, k]  # (n_batches, ...)
        inside = (first <= i) & (i < first + self._size[:, k])
        b = np.argmax(inside, axis=0)
        return self._offset[b, k] + r * self._size[b, k] + (i - self._first[b, k])

    def means(self, t: np.ndarray) -> np.ndarray:
        """Per replicate and component means of the values ``t`` of the points, ``(R, K)``."""
        sums = np.bincount(self.group, t, minlength=self.n_rep * self.n_comp)
        return sums.reshape(self.n_rep, self.n_comp) / self.counts

    def pooled_variances(self, t: np.ndarray) -> np.ndarray:
        """Per component sample variance of ``t`` over all replicates, ``(K,)``."""
        comp = self.group % self.n_comp
        n_k = self.counts * self.n_rep
        mean = np.bincount(comp, t, minlength=self.n_comp) / n_k
        dev = t - mean[comp]
        return np.bincount(comp, dev * dev, minlength=self.n_comp) / np.maximum(n_k - 1, 1)


def next_size(m: int) -> int:
    """Next sample size: 64, 96, 128, 192, 256, ... (factor 1.5 or 4/3)."""
    return m * 3 // 2 if m & (m - 1) == 0 else m * 4 // 3
