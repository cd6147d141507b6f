"""Plain Monte Carlo estimation of ``p_f = P(e_T > e_max)`` (paper Eq. 20).

Vectorised over samples, chunked so memory stays bounded whatever the sample count,
and reproducible: the standard normals are drawn row by row from one generator, so
the chunk size never changes the answer. :func:`monte_carlo_batch` evaluates many
poses on the same samples (common random numbers) with one matrix product per chunk.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from .._validate import fraction, integer, resolve_seed
from ..errors import InvalidParameterError
from ..limit_state.linear import squared_threshold
from .protocols import ErrorLimitState, LinearLimitState, require
from .result import Diagnostics, ReliabilityResult

__all__ = ["monte_carlo", "monte_carlo_batch"]

DEFAULT_SAMPLES = 100_000
DEFAULT_CHUNK = 1 << 13  # fits in cache: faster than larger chunks
#: Elements of the per-chunk error array in the batched path (~32 MB of float64).
BATCH_ELEMENTS = 4_000_000


def _check_counts(
    n_samples, target_cov, max_samples, chunk_size
) -> tuple[int | None, float | None, int, int]:
    if n_samples is not None and target_cov is not None:
        raise InvalidParameterError(
            f"give either n_samples or target_cov, not both (got n_samples={n_samples!r}, "
            f"target_cov={target_cov!r})"
        )
    if n_samples is None and target_cov is None:
        n_samples = DEFAULT_SAMPLES
    if n_samples is not None:
        n_samples = integer("n_samples", n_samples, minimum=2)
    if target_cov is not None:
        target_cov = fraction("target_cov", target_cov)
    return n_samples, target_cov, integer("max_samples", max_samples), integer("chunk_size", chunk_size)


def _result(
    ls: ErrorLimitState, failures: int, n: int, seconds: float, seed, target_cov
) -> ReliabilityResult:
    p = failures / n
    se = math.sqrt(p * (1.0 - p) / n)
    warnings = []
    if failures == 0:
        warnings.append(
            f"no failure in {n} samples: p_f is below about {3.0 / n:.1e} (95% upper bound); "
            "use method 'exact' or more samples"
        )
    elif failures < 10:
        warnings.append(f"only {failures} failures: the normal error bar is unreliable, use ci95")
    reached = target_cov is None or (failures > 0 and se / p <= target_cov)
    if not reached:
        warnings.append(f"target coefficient of variation {target_cov} not reached within {n} samples")
    return ReliabilityResult(
        method="mc",
        p_f=p,
        std_error=se,
        interval="wilson",
        failures=failures,
        n_samples=n,
        n_evaluations=n,
        seconds=seconds,
        seed=seed,
        e_max=ls.e_max,
        component=ls.component,
        diagnostics=Diagnostics(
            trusted=failures >= 10 and reached, warnings=tuple(warnings), details={"failures": failures}
        ),
        extras={"failures": failures, "target_cov": target_cov},
    )


def monte_carlo(
    limit_state: ErrorLimitState,
    *,
    n_samples: int | None = None,
    target_cov: float | None = None,
    max_samples: int = 10_000_000,
    seed: int | None = 0,
    rng: np.random.Generator | None = None,
    chunk_size: int = DEFAULT_CHUNK,
    progress=None,
) -> ReliabilityResult:
    """Monte Carlo ``p_f`` at one pose.

    Args:
        limit_state: The limit state (an :class:`~.protocols.ErrorLimitState`, e.g.
            :func:`pinclear.clearance_limit_state`).
        n_samples: Fixed sample count (default 100 000 when no target is given).
        target_cov: Instead, sample until the coefficient of variation of ``p_f``
            is at most this (checked after each chunk), up to ``max_samples``.
        max_samples: Cap for ``target_cov`` runs.
        seed: Seed of the generator (ignored when ``rng`` is given).
        rng: Explicit generator.
        chunk_size: Samples per vectorised chunk (memory bound); does not change
            the answer.
        progress: Optional callable ``progress(n_done, n_limit)`` after each chunk.
    """
    require(limit_state, ErrorLimitState, "mc")
    n_samples, target_cov, max_samples, chunk_size = _check_counts(
        n_samples, target_cov, max_samples, chunk_size
    )
    gen, seed_used = resolve_seed(seed, rng)
    start = time.perf_counter()
    limit = n_samples if n_samples is not None else max_samples
    e2 = squared_threshold(limit_state.e_max)
    failures = done = 0
    while done < limit:
        k = min(chunk_size, limit - done)
        err = limit_state.errors(gen.standard_normal((k, limit_state.dim)))
        failures += int(np.count_nonzero(np.einsum("ij,ij->i", err, err) > e2))
        done += k
        if progress is not None:
            progress(done, limit)
        if target_cov is not None and failures > 0:
            p = failures / done
            if math.sqrt((1.0 - p) / (done * p)) <= target_cov:
                break
    return _result(limit_state, failures, done, time.perf_counter() - start, seed_used, target_cov)


def monte_carlo_batch(
    limit_states: Sequence[LinearLimitState],
    *,
    n_samples: int = DEFAULT_SAMPLES,
    seed: int | None = 0,
    rng: np.random.Generator | None = None,
    chunk_size: int | None = None,
    progress=None,
) -> list[ReliabilityResult]:
    """Monte Carlo ``p_f`` at many poses on the same samples (common random numbers).

    All limit states must share their clearance model (same joints, means, covs,
    e_max and component); only the error map differs. Each chunk of samples is
    turned into screws once and multiplied by every pose's map at once. With the same
    seed, pose ``i`` gets exactly the answer of :func:`monte_carlo` on it alone.

    Args:
        progress: Optional callable ``progress(n_done)`` called after each chunk.
    """
    from .batch import check_common_model

    check_common_model(limit_states, "monte_carlo_batch")
    first = limit_states[0]
    res = first.clearances
    n_samples = integer("n_samples", DEFAULT_SAMPLES if n_samples is None else n_samples, minimum=2)
    gen, seed_used = resolve_seed(seed, rng)
    npose = len(limit_states)
    rows = np.hstack([ls.rows.T for ls in limit_states])  # (6n, 3P)
    act = np.hstack([ls.actuator_rows.T for ls in limit_states])  # (n_a, 3P)
    has_act = act.shape[0] > 0
    if chunk_size is None:
        chunk_size = max(256, min(DEFAULT_CHUNK, BATCH_ELEMENTS // (3 * npose)))
    else:
        chunk_size = integer("chunk_size", chunk_size)
    e2 = squared_threshold(first.e_max)
    failures = np.zeros(npose, dtype=np.int64)
    start = time.perf_counter()
    done = 0
    while done < n_samples:
        k = min(chunk_size, n_samples - done)
        u = gen.standard_normal((k, first.dim))
        err = res.screws(u).reshape(k, -1) @ rows
        if has_act:
            err += res.actuator_errors(u) @ act
        sq = err.reshape(k, npose, 3)
        failures += np.count_nonzero(np.einsum("kpi,kpi->kp", sq, sq) > e2, axis=0)
        done += k
        if progress is not None:
            progress(done)
    seconds = (time.perf_counter() - start) / npose
    # not a registered method (estimate() does not see it): record each pose's spec here
    return [
        replace(_result(ls, int(f), done, seconds, seed_used, None), clearance=ls.clearance)
        for ls, f in zip(limit_states, failures, strict=True)
    ]
