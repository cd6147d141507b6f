"""Where chunks run: in-process, on any ``concurrent.futures.Executor``, or on Dask.

:func:`run_chunks` is the one entry point: it hands every chunk's payload to a
function, in-process (``executor=None``), on an executor (``submit`` +
``concurrent.futures.as_completed``; payloads travel as cloudpickle bytes when
cloudpickle is installed, so process pools take closures too) or on a
``distributed.Client`` (``client.submit`` with retries: a chunk whose worker dies is
rerun on another worker by the scheduler). Results come back in finishing order and are
handed to a callback on the calling process (which stores them), so workers never need
access to the results directory.

A Dask worker's first chunk sets its process's glibc ``malloc`` thresholds
(:func:`tune_worker_malloc`): Dask's nanny starts workers with
``MALLOC_TRIM_THRESHOLD_=65536``, which switches off glibc's dynamic mmap threshold, so
every temporary array over 128 KiB (the batched kernel's ~12 MB product per block of
samples) is a fresh ``mmap`` whose pages are faulted in and zeroed again: 413 000 page
faults per Fig. 8 design instead of 3 400, and a chunk 1.25x slower than in-process.

:func:`dask_client` gives the client of ``--scheduler tcp://HOST:PORT`` or of a
``LocalCluster`` of ``--workers N`` processes started for one run (closed afterwards).
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import os
import pickle
import uuid
from collections.abc import Callable, Iterator, Mapping
from typing import Any

from .._validate import integer
from ..errors import PinclearError

__all__ = [
    "DASK_INSTALL",
    "ExecutionError",
    "blas_threads_per_worker",
    "dask_client",
    "dashboard_address",
    "run_chunks",
    "tune_worker_malloc",
]

#: What to install for the Dask backend.
DASK_INSTALL = 'pip install "pinclear[dask]"'
#: Times the scheduler reruns a chunk whose worker died or that raised a non-pinclear error.
RETRIES = 3
#: The BLAS / OpenMP thread-count variables a LocalCluster's nanny sets before it spawns a worker.
BLAS_ENVIRON = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")
#: glibc ``mallopt`` parameters and the values a worker process gets (:func:`tune_worker_malloc`):
#: allocations up to 32 MiB (glibc's largest mmap threshold on 64-bit) come from the heap,
#: and up to 64 MiB of free heap top is kept (glibc's own rule: twice the mmap threshold).
M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3
WORKER_MMAP_THRESHOLD = 32 * 2**20
WORKER_TRIM_THRESHOLD = 64 * 2**20
_MALLOC_TUNED: list = []


class ExecutionError(PinclearError):
    """Chunks could not be run: Dask missing, the scheduler unreachable or lost."""


def _import_distributed():
    try:
        import distributed
    except ImportError:
        raise ExecutionError(
            f"scheduler=/workers= and client= need Dask's distributed scheduler; install it with "
            f"{DASK_INSTALL}"
        ) from None
    return distributed


def _dumps(obj) -> bytes:
    try:
        import cloudpickle
    except ImportError:  # pragma: no cover - cloudpickle comes with dask
        return pickle.dumps(obj)
    return cloudpickle.dumps(obj)


def _call_pickled(blob: bytes):
    """Run ``fn(payload)`` from ``pickle.loads(blob)`` (cloudpickle output loads with pickle)."""
    fn, payload = pickle.loads(blob)
    return fn(payload)


def tune_worker_malloc() -> bool:
    """Set this process's glibc malloc thresholds for NumPy-bound chunks (once; True if set).

    Dask's nanny exports ``MALLOC_TRIM_THRESHOLD_=65536`` to its workers (to hand freed
    memory back to the OS quickly); setting any malloc parameter disables glibc's dynamic
    mmap threshold, so every array over 128 KiB is mmapped afresh and its pages faulted
    in and zeroed on first touch. The batched Monte Carlo kernel allocates a ~12 MB
    product per block of samples: on a worker that costs 25% of a chunk. Here allocations
    up to :data:`WORKER_MMAP_THRESHOLD` come from the heap, which keeps up to
    :data:`WORKER_TRIM_THRESHOLD` free at its top: what glibc's dynamic rule reaches
    in-process. No-op (False) off glibc. The results do not depend on it.
    """
    if _MALLOC_TUNED:
        return _MALLOC_TUNED[0]
    ok = False
    try:
        import ctypes
        import ctypes.util

        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        ok = bool(libc.mallopt(M_MMAP_THRESHOLD, WORKER_MMAP_THRESHOLD)) and bool(
            libc.mallopt(M_TRIM_THRESHOLD, WORKER_TRIM_THRESHOLD)
        )
    except (OSError, AttributeError):  # not glibc (macOS, musl without mallopt, Windows)
        ok = False
    _MALLOC_TUNED.append(ok)
    return ok


def _on_worker(fn: Callable, payload):
    """``fn(payload)`` on a Dask worker, after :func:`tune_worker_malloc`."""
    tune_worker_malloc()
    return fn(payload)


def _is_client(obj) -> bool:
    return type(obj).__name__ == "Client" and type(obj).__module__.startswith("distributed")


def run_chunks(
    fn: Callable,
    payloads: Mapping[int, object],
    on_result: Callable[[int, object], None],
    *,
    executor: concurrent.futures.Executor | None = None,
    client: Any = None,
    name: str = "pinclear",
) -> None:
    """Run ``fn(payloads[i])`` for every ``i`` and call ``on_result(i, result)`` as each finishes.

    Args:
        fn: A module-level function of one payload (it runs on the workers).
        payloads: Chunk index -> payload.
        on_result: Called on this process, in finishing order.
        executor: A ``concurrent.futures.Executor``, or None.
        client: A ``distributed.Client``, or None (in-process when both are None).
        name: Prefix of the Dask task keys (shown on the dashboard).

    Raises:
        ExecutionError: both ``executor`` and ``client`` given, or the scheduler lost.
        PinclearError: whatever a chunk raised (bad input found on a worker).
    """
    if executor is not None and client is not None:
        raise ExecutionError("give executor= or client=, not both")
    if executor is not None and _is_client(executor):
        executor, client = None, executor
    if client is not None:
        _run_dask(client, fn, payloads, on_result, name)
    elif executor is not None:
        if not isinstance(executor, concurrent.futures.Executor):
            raise ExecutionError(
                f"executor={executor!r} is not a concurrent.futures.Executor; give one, or a "
                "distributed.Client as client="
            )
        _run_futures(executor, fn, payloads, on_result)
    else:
        for index, payload in payloads.items():
            on_result(index, fn(payload))


def _run_futures(executor, fn, payloads, on_result) -> None:
    futures = {executor.submit(_call_pickled, _dumps((fn, p))): i for i, p in payloads.items()}
    try:
        for fut in concurrent.futures.as_completed(futures):
            on_result(futures[fut], fut.result())
    finally:
        for fut in futures:
            fut.cancel()


def _run_dask(client, fn, payloads, on_result, name: str) -> None:
    distributed = _import_distributed()
    # a fresh token per call: a key still known to the scheduler would hand back its old result
    token = uuid.uuid4().hex
    futures = {}
    try:
        for i, p in payloads.items():
            key = f"{name}-{token[:12]}-{i}"
            fut = client.submit(_on_worker, fn, p, key=key, pure=False, retries=RETRIES)
            futures[fut.key] = (i, fut)
        for fut in distributed.as_completed([f for _, f in futures.values()]):
            if fut.status == "cancelled":
                raise _lost(client, len(payloads))
            on_result(futures[fut.key][0], fut.result())
    except (OSError, TimeoutError, distributed.client.FutureCancelledError) as exc:
        raise _lost(client, len(payloads), exc) from None
    except concurrent.futures.CancelledError as exc:
        raise _lost(client, len(payloads), exc) from None
    finally:
        with contextlib.suppress(Exception):
            client.cancel([f for _, f in futures.values()], force=True)


def _lost(client, n: int, exc: BaseException | None = None) -> ExecutionError:
    addr = getattr(getattr(client, "scheduler", None), "address", None) or "the scheduler"
    why = f" ({type(exc).__name__}: {exc})" if exc is not None and str(exc) else ""
    return ExecutionError(
        f"lost the Dask scheduler {addr} before all {n} chunks finished{why}; the finished chunks "
        "are kept in the store: rerun the same command to resume"
    )


def dashboard_address(client) -> str | None:
    """The dashboard URL of a client's scheduler, or None when it serves none."""
    try:
        services = client.scheduler_info().get("services", {})
    except Exception:  # noqa: BLE001 - an address is a courtesy, never an error
        return None
    if "dashboard" not in services:
        return None
    return client.dashboard_link


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def blas_threads_per_worker(workers: int, cores: int | None = None) -> int:
    """BLAS threads each of ``workers`` single-threaded worker processes may use: ``cores // workers``.

    Dask's nanny pins every worker to one BLAS thread
    (``distributed.nanny.pre-spawn-environ``); that is right when the workers fill the
    cores, but a cluster of fewer workers than cores would leave cores idle that the
    float32 matrix products of the batched Monte Carlo kernel use in-process.
    """
    integer("workers", workers)
    return max(1, (cores or _cores()) // workers)


@contextlib.contextmanager
def _local_cluster(distributed, workers: int, blas_threads: int | None):
    import dask

    n = blas_threads_per_worker(workers) if blas_threads is None else integer("blas_threads", blas_threads)
    environ = {f"distributed.nanny.pre-spawn-environ.{k}": n for k in BLAS_ENVIRON}
    # a nanny writes its pre-spawn environment (MALLOC_TRIM_THRESHOLD_, the BLAS thread
    # counts) into this process's os.environ before spawning; put it back afterwards so
    # that processes started later from here do not inherit it
    saved = dict(os.environ)
    try:
        with dask.config.set(environ):  # read when the nannies are built, i.e. in LocalCluster()
            cluster = distributed.LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=":0",
                silence_logs=50,
            )
        with cluster, distributed.Client(cluster) as client:
            _restore_environ(saved)
            yield client
    finally:
        _restore_environ(saved)


def _restore_environ(saved: dict) -> None:
    for key in set(os.environ) - set(saved):
        os.environ.pop(key, None)
    for key, value in saved.items():
        if os.environ.get(key) != value:
            os.environ[key] = value


@contextlib.contextmanager
def dask_client(
    scheduler: str | None = None, workers: int | None = None, *, blas_threads: int | None = None
) -> Iterator[Any]:
    """The ``distributed.Client`` of ``scheduler`` or of a fresh ``LocalCluster`` of ``workers``.

    Yields None when neither is given (in-process). A cluster started here has
    ``workers`` processes with one task thread each, each allowed ``blas_threads`` BLAS
    threads (default :func:`blas_threads_per_worker`: ``cores // workers``, so one
    worker on two cores keeps both), and is closed on exit.

    Raises:
        ExecutionError: Dask not installed, both options given, or the scheduler unreachable.
    """
    if scheduler is None and workers is None:
        yield None
        return
    if scheduler is not None and workers is not None:
        raise ExecutionError("give scheduler= or workers=, not both")
    distributed = _import_distributed()
    if workers is not None:
        integer("workers", workers)
        with _local_cluster(distributed, workers, blas_threads) as client:
            yield client
        return
    if not str(scheduler).startswith(("tcp://", "tls://", "inproc://", "ws://", "wss://")):
        raise ExecutionError(f"scheduler={scheduler!r} must be an address like tcp://HOST:8786")
    try:
        client = distributed.Client(scheduler, timeout="20s")
    except (OSError, TimeoutError) as exc:
        raise ExecutionError(f"cannot reach the Dask scheduler {scheduler}: {exc}") from None
    try:
        yield client
    finally:
        with contextlib.suppress(Exception):
            client.close(timeout=10)
