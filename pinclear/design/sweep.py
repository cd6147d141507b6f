"""Design sweeps: GRI and GCI along a one-parameter family of designs.

A family maps a parameter value to a mechanism and a region (link lengths are plain
parameters of the URDF generators in :mod:`pinclear.mechanisms.dh`). All designs share the
same random numbers (same seed): differences between designs are not sampling noise
of independent runs.
"""

from __future__ import annotations

import csv
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._io import atomic_path
from .._serialize import to_jsonable
from ..clearance import ClearanceSpec
from ..errors import InvalidParameterError
from ..execution import IN_PROCESS, Execution
from ..execution.execution import refuse_execution_keywords
from ..workspace.indices import GriResult, workspace_gri

__all__ = ["SweepResult", "sweep"]


@dataclass(frozen=True)
class SweepResult:
    """GRI and GCI along a family of designs.

    Attributes:
        parameter: Name of the swept parameter.
        values: ``(K,)`` parameter values.
        designs: Per value, the design's named lengths (e.g. ``{"a2": .., "d4": ..}``).
        results: Per value, the :class:`~pinclear.workspace.indices.GriResult`.
        seconds: Wall time in [s].
        details: How it ran (``chunks_computed``, ``chunks_resumed`` when chunked).
    """

    parameter: str
    values: np.ndarray = field(repr=False)
    designs: tuple[dict, ...] = field(repr=False)
    results: tuple[GriResult, ...] = field(repr=False)
    seconds: float = 0.0
    details: dict = field(default_factory=dict, repr=False)

    @property
    def gri(self) -> np.ndarray:
        """``(K,)`` GRI per design."""
        return np.array([r.gri for r in self.results])

    @property
    def gri_std_error(self) -> np.ndarray:
        """``(K,)`` combined GRI uncertainty per design (NaN where unknown)."""
        return np.array([np.nan if r.std_error is None else r.std_error for r in self.results])

    @property
    def gci(self) -> np.ndarray:
        """``(K,)`` GCI per design."""
        return np.array([np.nan if r.gci is None else r.gci for r in self.results])

    def rows(self) -> list[dict]:
        """One dictionary per design: parameter, lengths, gri, gri_std_error, gci."""
        out = []
        for v, d, r in zip(self.values, self.designs, self.results, strict=True):
            row = {
                self.parameter: float(v),
                **{k: float(x) for k, x in d.items()},
                "gri": r.gri,
                "gri_std_error": r.std_error,
                "gci": r.gci,
            }
            out.append(row)
        return out

    def write_csv(self, path: str | Path, columns: Sequence[str] | None = None) -> Path:
        """Write :meth:`rows` as CSV (atomically)."""
        rows = self.rows()
        columns = list(columns or rows[0].keys())
        path = Path(path)
        with atomic_path(path) as tmp, tmp.open("w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=columns, extrasaction="ignore")
            writer.writeheader()
            for row in rows:
                writer.writerow({k: ("" if row.get(k) is None else repr(float(row[k]))) for k in columns})
        return path

    def _json_fields(self) -> dict:
        """The JSON shape: the parameter, one row per design (:meth:`rows`), the wall time
        and how it ran."""
        return {"parameter": self.parameter, "rows": self.rows(), "seconds": self.seconds, **self.details}

    def to_dict(self) -> dict:
        """JSON-friendly dictionary."""
        return to_jsonable(self)


def sweep(
    parameter: str,
    values: Sequence[float] | np.ndarray,
    family: Callable[[float], tuple[object, object, dict]],
    *,
    method: str = "mc",
    n_samples: int | None = None,
    seed: int | None = 0,
    on_unreachable: str = "error",
    progress: Callable[[int], None] | None = None,
    execution: Execution | None = None,
    **options,
) -> SweepResult:
    """GRI and GCI for each design of a family.

    Args:
        parameter: Name of the parameter (for tables).
        values: Parameter values.
        family: ``value -> (mechanism, region, lengths)``; raises
            :class:`~pinclear.errors.InvalidParameterError` for invalid values.
        method: As in :func:`~pinclear.workspace.indices.workspace_gri`.
        n_samples: As in :func:`~pinclear.workspace.indices.workspace_gri`.
        seed: As in :func:`~pinclear.workspace.indices.workspace_gri`; shared by all designs.
        on_unreachable: As in :func:`~pinclear.workspace.indices.workspace_gri`.
        **options: As in :func:`~pinclear.workspace.indices.workspace_gri`.
        progress: Called with the number of designs done (with an executor, a client
            or a store: with ``(designs done, designs)``).
        execution: Where the designs run (:class:`~pinclear.execution.Execution`; its
            ``chunk_size`` unused: one design per chunk): its ``executor`` or
            ``client`` (Dask) runs one design per task (the family is sent along, by
            cloudpickle where installed), ``store`` is the directory of a results store
            keeping each finished design so a rerun resumes from it, ``store_spec``
            extra entries of its spec (the family's description), ``progress`` takes
            ``(designs done, designs)``. None: in-process.

    Every design is one chunk computed by the same :func:`workspace_gri` call as
    in-process, so the results are the same bit for bit wherever they run.

    Raises:
        StoreMismatchError: ``execution.store`` holds a sweep with another spec.
        OutputError: ``execution.store`` cannot be written.
        TypeError: an :class:`~pinclear.execution.Execution` field passed on its own
            instead of inside ``execution``.
    """
    refuse_execution_keywords("sweep", options)
    vals = np.asarray(values, dtype=float).ravel()
    if vals.size == 0:
        raise InvalidParameterError(f"a sweep over {parameter!r} needs at least one value")
    if not np.all(np.isfinite(vals)):
        raise InvalidParameterError(f"sweep values of {parameter!r} must be finite: {vals.tolist()}")
    start = time.perf_counter()
    built = [family(float(v)) for v in vals]  # validate every design before any work
    task = _DesignTask(family, method, n_samples, seed, on_unreachable, dict(options))
    execution = IN_PROCESS if execution is None else execution
    if execution.distributed or execution.store is not None:
        if execution.progress is None:
            execution = execution.with_(progress=progress)
        results, details = _distributed_results(task, vals, built, execution)
        return SweepResult(
            parameter=parameter,
            values=vals,
            designs=tuple(dict(lengths) for _, _, lengths in built),
            results=results,
            seconds=time.perf_counter() - start,
            details=details,
        )
    results, designs = [], []
    for k, (mech, region, lengths) in enumerate(built):
        results.append(
            workspace_gri(
                mech,
                region,
                method=method,
                n_samples=n_samples,
                seed=seed,
                on_unreachable=on_unreachable,
                **options,
            )
        )
        designs.append(dict(lengths))
        if progress is not None:
            progress(k + 1)
    return SweepResult(
        parameter=parameter,
        values=vals,
        designs=tuple(designs),
        results=tuple(results),
        seconds=time.perf_counter() - start,
    )


@dataclass(frozen=True)
class _DesignTask:
    """What a worker needs to compute one design of a sweep."""

    family: Callable
    method: str
    n_samples: int | None
    seed: int | None
    on_unreachable: str
    options: dict

    def spec(self, parameter_values, built, extra: dict | None) -> dict:
        """The results store's spec: everything that determines the designs' results."""
        from .._version import __version__

        designs = []
        for (mech, region, lengths), v in zip(built, parameter_values, strict=True):
            clearance = getattr(mech, "clearance", None)
            designs.append(
                {
                    "value": float(v),
                    "mechanism": str(getattr(mech, "name", "")),
                    "lengths": {k: float(x) for k, x in dict(lengths).items()},
                    "region": str(getattr(region, "label", type(region).__name__)),
                    "e_max": float(mech.e_max),
                    "component": str(mech.component),
                    "clearance": clearance.to_dict()
                    if isinstance(clearance, ClearanceSpec)
                    else repr(clearance),
                }
            )
        return {
            "kind": "sweep",
            "pinclear_version": __version__,
            "method": self.method,
            "options": {k: repr(v) for k, v in sorted(self.options.items())},
            "n_samples": self.n_samples,
            "seed": self.seed,
            "on_unreachable": self.on_unreachable,
            "designs": designs,
            **(extra or {}),
        }


def _design_chunk(payload) -> tuple[dict, dict]:
    """One design of a sweep (runs on a worker): its GRI result as ``(arrays, record)``."""
    task, value = payload
    mech, region, _ = task.family(float(value))
    result = workspace_gri(
        mech,
        region,
        method=task.method,
        n_samples=task.n_samples,
        seed=task.seed,
        on_unreachable=task.on_unreachable,
        **task.options,
    )
    return gri_result_record(result)


#: GriResult fields stored as arrays (when not None).
_ARRAY_FIELDS = (
    "p_f",
    "p_f_std_error",
    "weights",
    "dexterity",
    "points",
    "configurations",
    "unreachable_points",
)


def gri_result_record(result: GriResult) -> tuple[dict, dict]:
    """A :class:`GriResult` as ``(arrays, record)`` for a results store (exact round trip)."""
    arrays = {k: getattr(result, k) for k in _ARRAY_FIELDS if getattr(result, k) is not None}
    record = {k: getattr(result, k) for k in GriResult.__dataclass_fields__ if k not in _ARRAY_FIELDS}
    record["warnings"] = list(result.warnings)
    return arrays, record


def gri_result_from_record(arrays: dict, record: dict) -> GriResult:
    """Inverse of :func:`gri_result_record`."""
    fields = dict(record)
    fields["warnings"] = tuple(fields.get("warnings", ()))
    fields["details"] = dict(fields.get("details", {}))
    for k in _ARRAY_FIELDS:
        fields[k] = np.asarray(arrays[k]) if k in arrays else None
    return GriResult(**fields)


def _distributed_results(task, vals, built, execution: Execution):
    """The designs' results, one chunk per design, through the execution layer."""
    from ..execution import ChunkPlan, ResultStore, run_plan

    plan = ChunkPlan(len(vals), 1, seed=task.seed)
    opened = None
    if execution.store is not None:
        spec = {**task.spec(vals, built, execution.store_spec), "plan": plan.to_dict()}
        opened = ResultStore.open(execution.store, spec, plan.n_chunks, bytes_per_chunk=1 << 18)
    out = run_plan(
        _design_chunk,
        lambda c: (task, float(vals[c.index])),
        plan,
        store=opened,
        executor=execution.executor,
        client=execution.client,
        progress=execution.progress,
        name="pinclear-sweep",
    )
    results = tuple(gri_result_from_record(arrays, record) for arrays, record in out.outputs)
    return results, {
        "n_chunks": plan.n_chunks,
        "chunks_computed": out.computed,
        "chunks_resumed": out.resumed,
    }
