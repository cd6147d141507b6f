"""The per-pose ``p_f`` estimates behind a GRI, batched, pose by pose or chunked.

Batched Monte Carlo or exact on shared samples, pose by pose through the method
registry, or in chunks of poses through an execution (resumable from its store).
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..execution import Execution
from ..limit_state import ClearanceLimitState
from ..reliability import METHODS, estimate, method_options


@dataclass(frozen=True)
class _PoseEstimates:
    """Per-pose ``p_f`` of one GRI evaluation and what the average's error is made of."""

    p_f: np.ndarray
    std_error: np.ndarray
    value: float
    sampling: float | None
    kind: str
    n_samples: int
    seed: int | None
    warnings: tuple[str, ...] = ()
    details: dict = field(default_factory=dict)


def _batched_estimates(states, w, *, n_samples, seed, dtype, progress) -> _PoseEstimates:
    """All poses at once on common random numbers (:mod:`pinclear.reliability.batch`)."""
    from ..reliability.batch import batch_failure_counts

    if all_loaded(states):  # each pose its own directions, one product on shared features
        from ..reliability.batch_loaded import loaded_failure_counts

        counts = loaded_failure_counts(
            states, n_samples=n_samples or 100_000, seed=seed, dtype=dtype, progress=progress
        )
        return _estimates_from_counts(counts, w)
    counts = batch_failure_counts(
        states, n_samples=n_samples or 100_000, seed=seed, dtype=dtype, progress=progress
    )
    return _estimates_from_counts(counts, w)


def _estimates_from_counts(counts, w) -> _PoseEstimates:
    """The GRI's pose estimates from the batched failure counts of all poses."""
    value, sampling = counts.weighted_mean(w)
    n_states = counts.failures.size
    warnings = []
    if np.any(counts.failures == 0):
        zero = int(np.count_nonzero(counts.failures == 0))
        warnings.append(
            f"{zero} of {n_states} points had no failure in {counts.n_samples} samples (p_f < "
            f"~{3.0 / counts.n_samples:.1e} there); use method 'exact' for small p_f"
        )
    return _PoseEstimates(
        p_f=counts.p_f,
        std_error=counts.std_error,
        value=value,
        sampling=sampling,
        kind="batch-means" if sampling is not None else "none",
        n_samples=counts.n_samples,
        seed=counts.seed,
        warnings=tuple(warnings),
        details={
            "kernel": counts.kernel,
            "dtype": counts.dtype,
            "batch_seconds": counts.seconds,
            "n_batches": int(counts.batch_sizes.size),
        },
    )


#: Options of the exact method that the batched exact path accepts.
_EXACT_BATCH_OPTIONS = frozenset({"target_cov", "max_samples", "rtol", "n_replicates"})
#: Per-pose relative standard error of the batched exact path unless ``target_cov`` is given.
EXACT_BATCH_TARGET_COV = 0.05


def _clearance_states(states) -> bool:
    return all(isinstance(ls, ClearanceLimitState) for ls in states)


def all_loaded(states) -> bool:
    """Whether every pose is a linear loaded-contact limit state
    (:mod:`pinclear.reliability.batch_loaded` counts them on shared features)."""
    return all(isinstance(ls, ClearanceLimitState) and ls.clearances.contact is not None for ls in states)


def shares_screws(states) -> bool:
    """Whether the poses' limit states are linear under the random contact model, so the
    batched paths (one screw draw, or shared angle points, for every pose) apply; the
    loaded contact model orients each pose's clearances by its own load (pose by pose)."""
    return all(isinstance(ls, ClearanceLimitState) and ls.clearances.contact is None for ls in states)


def _exact_batched(method, batched, chunked, n_samples, options, states) -> bool:
    """Whether ``gri`` runs the exact method on shared angle points for all poses at once
    (:mod:`pinclear.reliability.exact.batch`): method ``"exact"``, not chunked, no fixed
    ``n_samples``, only options that path takes, linear clearance limit states."""
    return (
        method == "exact"
        and batched is not False
        and not chunked
        and n_samples is None
        and set(options) <= _EXACT_BATCH_OPTIONS
        and _clearance_states(states)
    )


def _batched_exact_estimates(states, w, *, seed, options) -> _PoseEstimates:
    """All poses at once with the exact method on shared angle points."""
    from ..reliability.exact.batch import batch_conditional_exact

    opts = {"target_cov": EXACT_BATCH_TARGET_COV, **options}
    res = batch_conditional_exact(states, seed=seed, **opts)
    value, sampling = res.weighted_mean(w)
    untrusted = int(np.count_nonzero(~res.trusted))
    warnings = (
        (f"{untrusted} of {res.p_f.size} p_f estimates did not reach target_cov {opts['target_cov']}",)
        if untrusted
        else ()
    )
    return _PoseEstimates(
        p_f=res.p_f,
        std_error=res.std_error,
        value=value,
        sampling=sampling,
        kind="replicates",
        n_samples=int(res.n_samples.max()),
        seed=res.details["seed"],
        warnings=warnings,
        details={**res.details, "batch_seconds": res.seconds, "target_cov": opts["target_cov"]},
    )


def _pose_results(states, *, method, n_samples, seed, progress, options) -> list:
    """One reliability estimate per pose, all with the same seed (without ``n_samples``
    the method's ``pose_samples`` where it declares a fixed count per pose)."""
    opts = dict(options)
    per_pose = METHODS[method].pose_samples
    if n_samples is not None or per_pose is not None:
        opts["n_samples"] = n_samples if n_samples is not None else per_pose
    if seed is not None and "rng" not in opts and "seed" in method_options(method):
        opts["seed"] = seed
    results = []
    for k, ls in enumerate(states):
        results.append(estimate(ls, method, **opts))
        if progress is not None:
            progress(k + 1)
    return results


def _pose_by_pose_estimates(states, w, *, method, n_samples, seed, progress, options) -> _PoseEstimates:
    """One reliability estimate per pose, all with the same seed."""
    results = _pose_results(
        states, method=method, n_samples=n_samples, seed=seed, progress=progress, options=options
    )
    return _estimates_from_poses(
        w,
        method=method,
        p=np.array([r.p_f for r in results]),
        se=np.array([np.nan if r.std_error is None else r.std_error for r in results]),
        untrusted=sum(1 for r in results if not r.diagnostics.trusted),
        n_samples=int(max(r.n_samples for r in results)),
        seed=results[0].seed,
    )


def _estimates_from_poses(w, *, method, p, se, untrusted, n_samples, seed) -> _PoseEstimates:
    """The GRI's pose estimates from per-pose ``p_f`` and standard errors."""
    if np.all(np.isfinite(se)):
        sampling, kind = float(w @ se), "correlated-bound"
    else:
        sampling, kind = None, "none"
    warnings = (
        (f"{untrusted} of {p.size} p_f estimates are flagged untrusted by method {method!r}",)
        if untrusted
        else ()
    )
    return _PoseEstimates(
        p_f=p,
        std_error=se,
        value=float(w @ p),
        sampling=sampling,
        kind=kind,
        n_samples=n_samples,
        seed=seed,
        warnings=warnings,
    )


def _states_fingerprint(states) -> str:
    """SHA-256 of what the poses' ``p_f`` depend on: error-map rows and clearance model."""
    import hashlib

    h = hashlib.sha256()
    for ls in states:
        h.update(type(ls).__name__.encode())
        for name in ("rows", "actuator_rows"):
            a = getattr(ls, name, None)
            if a is not None:
                h.update(np.ascontiguousarray(a, dtype=float).tobytes())
        res = getattr(ls, "clearances", None)
        for name in ("means", "cov", "sigma_q"):
            a = getattr(res, name, None)
            if a is not None:
                h.update(np.ascontiguousarray(a, dtype=float).tobytes())
        h.update(repr((getattr(ls, "e_max", None), getattr(ls, "component", None))).encode())
    return h.hexdigest()


def _chunk_estimates(payload) -> tuple[dict, dict]:
    """The raw estimates of one chunk of poses (runs on a worker): ``(arrays, record)``."""
    states, run = payload
    t0 = time.perf_counter()
    if run.batched:
        from ..reliability.batch import batch_failure_counts

        c = batch_failure_counts(states, n_samples=run.n_samples or 100_000, seed=run.seed, dtype=run.dtype)
        arrays = {"failures": c.failures, "batch_failures": c.batch_failures, "batch_sizes": c.batch_sizes}
        record = {"n_samples": c.n_samples, "seed": c.seed, "kernel": c.kernel, "dtype": c.dtype}
    else:
        results = _pose_results(
            states,
            method=run.method,
            n_samples=run.n_samples,
            seed=run.seed,
            progress=None,
            options=run.options,
        )
        arrays = {
            "p_f": np.array([r.p_f for r in results], dtype=float),
            "std_error": np.array([np.nan if r.std_error is None else r.std_error for r in results]),
            "trusted": np.array([r.diagnostics.trusted for r in results], dtype=bool),
            "n_samples": np.array([r.n_samples for r in results], dtype=np.int64),
        }
        record = {"seed": results[0].seed}
    return arrays, {**record, "seconds": time.perf_counter() - t0}


@dataclass(frozen=True)
class _ChunkedRun:
    """How the pose estimates of a GRI are computed chunk by chunk (the worker's recipe)."""

    method: str
    batched: bool
    n_samples: int | None
    seed: int | None
    dtype: str
    options: dict
    chunk_size: int | None = None

    def spec(self, states, plan, extra: Mapping[str, Any] | None) -> dict:
        """The results store's spec: everything that determines the chunks."""
        from .._version import __version__

        return {
            "kind": "gri",
            "pinclear_version": __version__,
            "method": self.method,
            "options": {k: repr(v) for k, v in sorted(self.options.items())},
            "batched": self.batched,
            "n_samples": self.n_samples,
            "seed": self.seed,
            "dtype": self.dtype,
            "e_max": float(states[0].e_max),
            "component": str(states[0].component),
            "poses": {"n": len(states), "sha256": _states_fingerprint(states)},
            "plan": plan.to_dict(),
            **(extra or {}),
        }

    def estimates(self, states, w, execution: Execution) -> _PoseEstimates:
        """Split ``states`` into chunks, run (or read) them, and merge their estimates."""
        from ..execution import DEFAULT_CHUNK_POSES, ChunkPlan, ResultStore, run_plan

        size = DEFAULT_CHUNK_POSES if self.chunk_size is None else self.chunk_size
        plan = ChunkPlan(len(states), size, seed=self.seed)
        opened = None
        store = execution.store  # a directory, opened here under this run's spec
        if store is not None:
            n = self.n_samples or 100_000
            per_chunk = 8 * plan.chunk_size * (2 + min(n, 64)) + 4096
            opened = ResultStore.open(
                store, self.spec(states, plan, execution.store_spec), plan.n_chunks, bytes_per_chunk=per_chunk
            )
        out = run_plan(
            _chunk_estimates,
            lambda c: (states[c.start : c.stop], self),
            plan,
            store=opened,
            executor=execution.executor,
            client=execution.client,
            progress=execution.progress,
            name="pinclear-gri",
        )
        est = self._merged(out.outputs, w, states)
        details = {**est.details, "n_chunks": plan.n_chunks, "chunk_size": plan.chunk_size}
        details.update(chunks_computed=out.computed, chunks_resumed=out.resumed)
        return replace(est, details=details)

    def _merged(self, outputs, w, states) -> _PoseEstimates:
        arrays = [a for a, _ in outputs]
        records = [r for _, r in outputs]
        if self.batched:
            from ..reliability.batch import BatchCounts

            counts = BatchCounts(
                failures=np.concatenate([a["failures"] for a in arrays]),
                n_samples=int(records[0]["n_samples"]),
                batch_failures=np.hstack([a["batch_failures"] for a in arrays]),
                batch_sizes=arrays[0]["batch_sizes"],
                seed=records[0]["seed"],
                dtype=records[0]["dtype"],
                kernel="+".join(sorted({r["kernel"] for r in records})),
                seconds=float(sum(r["seconds"] for r in records)),
                e_max=float(states[0].e_max),
                component=str(states[0].component),
            )
            return _estimates_from_counts(counts, w)
        return _estimates_from_poses(
            w,
            method=self.method,
            p=np.concatenate([a["p_f"] for a in arrays]),
            se=np.concatenate([a["std_error"] for a in arrays]),
            untrusted=int(sum(np.count_nonzero(~a["trusted"]) for a in arrays)),
            n_samples=int(max(int(a["n_samples"].max()) for a in arrays)),
            seed=records[0]["seed"],
        )
