"""Items split once into chunks, mapped over many times (the evaluations of an optimiser).

An optimiser step evaluates the same poses at a few points (the Jacobian's forward
differences) and the next step at others: the poses' data does not change, only the
points. :class:`ChunkedItems` splits the items into chunks of ``chunk_size`` once; on a
``distributed.Client`` it scatters every chunk to every worker once (``broadcast``), so
each later :meth:`~ChunkedItems.map` sends only the function and the points. Results
come back in item order, so a map is the same, bit for bit, as the in-process loop
``[fn(items[i:i+1], *args)[0] ...]`` whenever ``fn`` treats its items independently.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from .._validate import integer
from .chunks import ChunkPlan
from .executors import run_chunks

__all__ = ["ChunkedItems", "parallel_slots"]


def parallel_slots(executor=None, client=None) -> int:
    """How many chunks can run at once: the cluster's worker threads, the executor's
    workers, or 1 in-process."""
    if client is not None:
        try:
            return max(1, int(sum(client.nthreads().values())))
        except Exception:  # noqa: BLE001 - a sizing hint, never an error
            return 2
    if executor is not None:
        return max(1, int(getattr(executor, "_max_workers", 2) or 2))
    return 1


def _apply(payload):
    """``list(fn(part, *args))`` on a worker (the part arrives resolved by Dask)."""
    fn, part, args = payload
    return list(fn(part, *args))


class ChunkedItems:
    """``items`` in chunks of ``chunk_size``, kept where the chunks run.

    Args:
        items: The items (poses, their data).
        chunk_size: Items per chunk (default: one chunk per :func:`parallel_slots`; the
            items of an optimiser's map cost about the same each, and every chunk is a
            round trip).
        executor: A ``concurrent.futures.Executor`` (the chunks travel with every map).
        client: A ``distributed.Client`` (with ``keep``, the chunks are scattered to every
            worker once).
        name: Task-key prefix on the Dask dashboard.
        keep: Scatter the chunks once for many maps (False: one map; they travel with it).
    """

    def __init__(
        self,
        items: Sequence,
        chunk_size: int | None = None,
        *,
        executor=None,
        client=None,
        name: str = "pinclear",
        keep: bool = True,
    ):
        if chunk_size is None:
            chunk_size = max(1, -(-len(items) // parallel_slots(executor, client)))
        plan = ChunkPlan(len(items), integer("chunk_size", chunk_size), seed=None)
        self.parts = [list(items[c.start : c.stop]) for c in plan.chunks()]
        self.executor, self.client, self.name = executor, client, name
        self.handles = self.parts
        if client is not None and keep:
            self.handles = client.scatter(self.parts, broadcast=True, hash=False)
        self.maps = 0

    def map(self, fn: Callable, *args) -> list:
        """``fn(chunk, *args)`` (a list, one entry per item) of every chunk, concatenated in item order.

        ``fn`` must be a module-level function (it runs on the workers).
        """
        payloads = {i: (fn, h, args) for i, h in enumerate(self.handles)}
        outs: dict = {}
        run_chunks(
            _apply, payloads, outs.__setitem__, executor=self.executor, client=self.client, name=self.name
        )
        self.maps += 1
        return [r for i in range(len(self.parts)) for r in outs[i]]
