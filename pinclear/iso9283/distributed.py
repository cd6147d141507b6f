"""A fleet simulation split over workers: groups of seeded blocks, merged in order.

The blocks of :data:`~pinclear.iso9283.simulate.ROBOTS_PER_BLOCK` robots draw their random
numbers from ``(seed, block)`` alone, so a fleet run on a ``concurrent.futures.Executor``
or a Dask ``distributed.Client`` (:func:`pinclear.execution.run_chunks`) gives exactly the
in-process numbers.
"""

from __future__ import annotations

from typing import cast

import numpy as np

from .._validate import integer
from ..execution import IN_PROCESS, Execution
from ..execution.execution import refuse_execution_keywords
from .simulate import ROBOTS_PER_BLOCK, Iso9283Result, merge_blocks, simulate_fleet

__all__ = ["simulate_fleet_on"]


def _fleet_chunk(payload: tuple) -> Iso9283Result:
    mechanism, poses, blocks, options = payload
    return simulate_fleet(mechanism, poses, blocks=blocks, **options)


def simulate_fleet_on(
    mechanism, poses, *, execution: Execution | None = None, n_chunks: int | None = None, **options
) -> Iso9283Result:
    """:func:`~pinclear.iso9283.simulate.simulate_fleet` with its blocks run on the
    ``execution``'s executor or client (in-process without one), ``n_chunks`` groups of
    blocks (default: one per block, at most 32).

    Raises:
        TypeError: an :class:`~pinclear.execution.Execution` field (``executor=``, ...)
            passed on its own instead of inside ``execution``.
    """
    from ..execution import run_chunks

    refuse_execution_keywords("simulate_fleet_on", options)
    execution = IN_PROCESS if execution is None else execution
    fleet = integer("fleet", options.get("fleet", 1000), minimum=1)
    n_blocks = -(-fleet // ROBOTS_PER_BLOCK)
    n_chunks = min(n_blocks, 32) if n_chunks is None else integer("n_chunks", n_chunks, minimum=1)
    groups = [g.tolist() for g in np.array_split(np.arange(n_blocks), min(n_chunks, n_blocks))]
    payloads = {i: (mechanism, poses, g, options) for i, g in enumerate(groups)}
    parts: dict[int, Iso9283Result] = {}

    def keep(index: int, result: object) -> None:
        parts[index] = cast(Iso9283Result, result)  # what _fleet_chunk returns

    run_chunks(
        _fleet_chunk, payloads, keep, executor=execution.executor, client=execution.client, name="iso9283"
    )
    return merge_blocks([parts[i] for i in sorted(parts)])
