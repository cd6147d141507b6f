"""Execution layer: chunk plans, where the chunks run, and a resumable results store.

* :mod:`~pinclear.execution.chunks`: :class:`ChunkPlan` (items split into chunks, the
  seed of each fixed by its index alone);
* :mod:`~pinclear.execution.executors`: :func:`run_chunks` in-process, on a
  ``concurrent.futures.Executor`` or on a ``distributed.Client``; :func:`dask_client`
  for ``--scheduler`` / ``--workers`` (:func:`blas_threads_per_worker`: BLAS threads per
  worker of a local cluster; :func:`tune_worker_malloc`: a worker's glibc malloc thresholds);
* :mod:`~pinclear.execution.store`: :class:`ResultStore`, one atomically written file
  per finished chunk under the run's spec;
* :mod:`~pinclear.execution.maps`: :class:`ChunkedItems`, items split into chunks once
  and mapped over many times (an optimiser's evaluations), :func:`parallel_slots`;
* :mod:`~pinclear.execution.runner`: :func:`run_plan` (store + executor);
* :mod:`~pinclear.execution.staged`: a run's ``--out`` built from its results stores
  (``OUT.partial`` resumed, ``OUT/store`` rebuilt, a changed spec refused, the outputs
  staged and renamed into place), shared by ``gri``, ``sweep`` and ``paper``;
* :mod:`~pinclear.execution.progress`: :class:`ChunkProgress`, the progress bar;
* :mod:`~pinclear.execution.estimates`: how long a request would run (a timed pilot).

This package imports nothing above it (no Pinocchio, no reliability methods): the
workspace and design layers call it. See ``docs/distributed.md``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import lazy_getattr

#: Public name -> the submodule that defines it, imported on first access (PEP 562): a
#: command that only needs :mod:`~pinclear.execution.estimates` loads nothing else.
_EXPORTS: dict[str, str] = {
    "DEFAULT_CHUNK_POSES": ".chunks",
    "Chunk": ".chunks",
    "ChunkPlan": ".chunks",
    "chunk_seed": ".chunks",
    "IN_PROCESS": ".execution",
    "Execution": ".execution",
    "DASK_INSTALL": ".executors",
    "ExecutionError": ".executors",
    "blas_threads_per_worker": ".executors",
    "dashboard_address": ".executors",
    "dask_client": ".executors",
    "run_chunks": ".executors",
    "tune_worker_malloc": ".executors",
    "ChunkedItems": ".maps",
    "parallel_slots": ".maps",
    "ChunkProgress": ".progress",
    "PlanOutputs": ".runner",
    "run_plan": ".runner",
    "ResultStore": ".store",
    "StoreMismatchError": ".store",
    "spec_difference": ".store",
}

if TYPE_CHECKING:
    from .chunks import DEFAULT_CHUNK_POSES, Chunk, ChunkPlan, chunk_seed
    from .execution import IN_PROCESS, Execution
    from .executors import (
        DASK_INSTALL,
        ExecutionError,
        blas_threads_per_worker,
        dashboard_address,
        dask_client,
        run_chunks,
        tune_worker_malloc,
    )
    from .maps import ChunkedItems, parallel_slots
    from .progress import ChunkProgress
    from .runner import PlanOutputs, run_plan
    from .store import ResultStore, StoreMismatchError, spec_difference


__getattr__ = lazy_getattr(__name__, _EXPORTS)


__all__ = [
    "DEFAULT_CHUNK_POSES",
    "DASK_INSTALL",
    "Chunk",
    "Execution",
    "IN_PROCESS",
    "ChunkedItems",
    "ChunkPlan",
    "ChunkProgress",
    "ExecutionError",
    "PlanOutputs",
    "ResultStore",
    "StoreMismatchError",
    "blas_threads_per_worker",
    "chunk_seed",
    "dashboard_address",
    "dask_client",
    "parallel_slots",
    "run_chunks",
    "run_plan",
    "spec_difference",
    "tune_worker_malloc",
]
