"""A paper study as chunks in results stores: resumed when partial, rebuilt when complete.

A study module describes its computation as :class:`Part` s (chunks of one function)
in :func:`plan` and writes its figures, CSVs and summary from the chunks' stored
``(arrays, record)`` in ``build``. :func:`run_study` runs it for ``pinclear paper``
through the general machinery of :mod:`pinclear.execution.staged` (the same as
``pinclear sweep --out`` and ``pinclear gri --out``): ``OUT.partial/`` while it runs
and for resuming, ``OUT/store`` to rebuild a complete result without recomputing, a
changed spec refused unless ``--force``, the outputs staged and renamed into place.
Before any work a timed pilot of the remaining chunks estimates the run
(:mod:`pinclear.cli.duration`).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Generic, TypeVar

from ...errors import OutputError, PinclearError
from ...execution import ChunkPlan, ChunkProgress, ResultStore, run_plan
from ...execution.chunks import Chunk
from ...execution.estimates import report_duration
from ...execution.staged import output_target, run_staged

__all__ = ["Part", "StudyPlan", "compute_parts", "design_pilot", "run_study", "run_without_store"]

#: Estimated size of one chunk file, for the store's free-space check [bytes].
CHUNK_BYTES = 1 << 20


@dataclass(frozen=True)
class Part:
    """One stage of a study: ``fn(payloads[i])`` for each chunk ``i``.

    Attributes:
        name: The part's name (its store's directory).
        fn: Module-level function ``payload -> (arrays, record)`` (it may run on a worker).
        payloads: One payload per chunk.
        pilot: ``pilot(p, s)`` runs ``p`` poses at ``s`` samples each (None: no estimate).
        poses: Poses of the whole part (the pilot's extrapolation), with ``samples``.
        samples: Samples per pose; None: a chunk's cost does not depend on a sample
            count, the pilot computes a few real chunks (kept, not recomputed).
        sweep: For a part run by :func:`pinclear.design.sweep`: ``sweep(store, client,
            progress, spec)`` returns its :class:`~pinclear.design.SweepResult` (``fn`` unused).
        unit: What ``poses`` counts (``"pose"`` or ``"design"``), for messages.
        calls: Separate batched calls the part's poses are split into (each draws its
            samples once for all its poses: the pilot fits that, see
            :func:`pinclear.cli.duration.batched_estimate`).
    """

    name: str
    fn: Callable | None
    payloads: Sequence = field(repr=False)
    pilot: Callable[[int, int], object] | None = field(default=None, repr=False)
    poses: int = 0
    samples: int | None = None
    sweep: Callable | None = field(default=None, repr=False)
    unit: str = "pose"
    calls: int = 1

    @property
    def n_chunks(self) -> int:
        """Chunks of the part."""
        return len(self.payloads)


def design_pilot(payloads: Sequence, run_one: Callable[[object, int], object]) -> Callable[[int, int], None]:
    """The pilot of a part of one chunk per design: ``pilot(p, n)`` runs ``run_one(payload,
    n)`` on ``p`` designs spread evenly over ``payloads`` (first, last and between)."""

    def pilot(p: int, n: int) -> None:
        for k in range(p):
            run_one(payloads[round(k * (len(payloads) - 1) / max(p - 1, 1))], n)

    return pilot


#: A study's settings (a dict, or a :class:`~pinclear.paper.studies.common.StudySettings`).
S = TypeVar("S")


@dataclass(frozen=True)
class StudyPlan(Generic[S]):
    """What a study computes: its settings and parts.

    Attributes:
        settings: The study's settings (passed to its ``build``).
        parts: The parts, in the order they run.
        samples: The samples per pose shown in messages (``--samples``).
        hint: What to change, besides ``--yes``, for a shorter run.
    """

    settings: S = field(repr=False)
    parts: tuple[Part, ...]
    samples: int
    hint: str = "ask for fewer samples (samples=) or coarse grids (quick=True)"


def _done(work: Path | None, part: Part) -> set[int]:
    """Chunks of ``part`` already stored under ``work`` (reading only; None: no store)."""
    if work is None:
        return set()
    return ResultStore(work / part.name, {}, part.n_chunks).done()


def _spread(todo: list[int], k: int) -> list[int]:
    """``k`` indices spread evenly over ``todo`` (first, last and between)."""
    if k >= len(todo):
        return list(todo)
    return sorted({todo[round(i * (len(todo) - 1) / max(k - 1, 1))] for i in range(k)})


def _part_estimate(part: Part, todo: list[int], cache: dict) -> tuple[float, str] | None:
    """``(seconds, what the pilot ran)`` of the chunks ``todo`` of ``part``, or None."""
    from ...execution import estimates as duration

    if part.samples is None:  # real chunks at the real settings: kept for the run
        fn = part.fn
        if fn is None:
            return None
        # a few big chunks: one of them; many: a sixteenth of them, at least 4
        pick = _spread(todo, 1 if len(todo) <= 8 else max(duration.PILOT_POSES, len(todo) // 16))

        def pilot(p: int, s: int) -> None:
            for i in pick[:p]:
                cache[i] = fn(part.payloads[i])

        seconds = duration.time_pilot(pilot, len(pick), 0) * len(todo) / len(pick)
        return seconds, duration.plural(len(pick), part.unit)
    poses = _poses(part, todo)
    if part.pilot is None or poses < 1 or part.samples < 1:
        return None
    if part.unit == "pose" and poses * part.samples < duration.PILOT_FROM:
        return None  # a design is many poses: always worth a pilot
    if part.unit == "pose":  # poses batched in calls that share their samples
        calls = max(1, round(part.calls * len(todo) / part.n_chunks))
        seconds, p, s = duration.batched_estimate(part.pilot, poses=poses, samples=part.samples, calls=calls)
    else:  # a design is many poses: one is pilot enough
        seconds, p, s = duration.pilot_estimate(part.pilot, poses=poses, samples=part.samples, pilot_poses=1)
    return seconds, f"{duration.plural(p, part.unit)} x {s} samples"


def _poses(part: Part, todo: list[int]) -> int:
    """Poses (or designs) of the chunks ``todo`` of ``part``."""
    return round(part.poses * len(todo) / part.n_chunks)


def estimate(
    plan: StudyPlan, work: Path | None, *, yes: bool, command: str
) -> tuple[dict[str, dict], float | None]:
    """Time a pilot of every part's remaining chunks (those not stored under ``work``);
    refuse over an hour without ``yes``.

    Returns:
        Per part, the chunks the pilot computed (index -> output), for the run to keep;
        and the estimated seconds (None: no pilot ran).

    Raises:
        InvalidParameterError: estimated over an hour without ``yes``.
    """
    from ...execution import estimates as duration

    caches: dict[str, dict] = {part.name: {} for part in plan.parts}
    seconds, pilots = 0.0, []
    counts: dict[str, int] = {}
    for part in plan.parts:
        todo = sorted(set(range(part.n_chunks)) - _done(work, part))
        if not todo:
            continue
        try:
            got = _part_estimate(part, todo, caches[part.name])
        except PinclearError:  # the real run reports it
            caches[part.name].clear()
            got = None
        if got is not None:
            seconds += got[0]
            pilots.append(f"{part.name}: {got[1]}")
        unit, n = part.unit, len(todo) if part.samples is None else _poses(part, todo)
        counts[unit] = counts.get(unit, 0) + n
    if pilots:
        what = " and ".join(duration.plural(n, unit) for unit, n in counts.items())
        duration.confirm_duration(
            seconds,
            yes=yes,
            command=command,
            request=f"with samples={plan.samples} over {what}",
            pilot="; ".join(pilots),
            hint=plan.hint,
        )
    return caches, seconds if pilots else None


def _payloads_of(part: Part) -> Callable[[Chunk], object]:
    """``chunk -> payload`` of the part's chunks."""
    return lambda c: part.payloads[c.index]


def _store_spec(spec: dict, part: Part) -> dict:
    return {"paper": spec, "part": part.name}


def compute_parts(plan: StudyPlan, work: Path | None, spec: dict, *, caches=None, client=None, quiet=True):
    """Every part's chunks, from the stores under ``work`` where stored (None: no store).

    Returns:
        ``(results, computed, resumed)``: per part its outputs in chunk order (a
        :class:`~pinclear.design.SweepResult` for a sweep part), and chunk counts.
    """
    from ...execution.store import StoreMismatchError

    results, computed, resumed = {}, 0, 0
    caches = caches or {}
    for part in plan.parts:
        progress = ChunkProgress(not quiet and sys.stderr.isatty(), desc=part.name)
        try:
            if part.sweep is not None:
                store = None if work is None else work / part.name
                res = part.sweep(store, client, progress, spec)
                results[part.name] = res
                computed += res.details.get("chunks_computed", part.n_chunks)
                resumed += res.details.get("chunks_resumed", 0)
                continue
            store = None
            if work is not None:
                store = ResultStore.open(
                    work / part.name, _store_spec(spec, part), part.n_chunks, bytes_per_chunk=CHUNK_BYTES
                )
                for i, out in caches.get(part.name, {}).items():
                    if i not in store.done():
                        store.write(i, *out)
                        computed += 1
            assert part.fn is not None  # a part is a sweep or has a chunk function
            got = run_plan(
                part.fn,
                _payloads_of(part),
                ChunkPlan(part.n_chunks, 1, seed=None),
                store=store,
                client=client,
                progress=progress,
                name=f"pinclear-paper-{part.name}",
            )
        except StoreMismatchError as exc:
            raise OutputError(f"{exc}") from None
        finally:
            progress.close()
        results[part.name] = list(got.outputs)
        computed += got.computed
        resumed += got.resumed - (len(caches.get(part.name, {})) if work is not None else 0)
    return results, computed, resumed


def run_study(mod, args, spec: dict, *, command: str, clients) -> int:
    """Run study module ``mod`` for ``pinclear paper`` (see the module docstring).

    ``clients()`` opens the run's Dask client (None in-process) as a context manager
    yielding ``(client, progress)``: the command line's execution options.
    """
    quiet = bool(getattr(args, "quiet", False))
    plan = mod.plan(args)
    target = output_target(args.out, spec, force=bool(getattr(args, "force", False)))
    caches, estimated = estimate(plan, target.stored, yes=bool(getattr(args, "yes", False)), command=command)
    started = time.perf_counter()

    def compute(work: Path):
        with clients() as (client, _):
            return compute_parts(plan, work, spec, caches=caches, client=client, quiet=quiet)

    status = run_staged(
        target,
        spec,
        {part.name: part.n_chunks for part in plan.parts},
        compute,
        lambda tmp, results: mod.build(tmp, plan, results, args),
        command=command,
        quiet=quiet,
    )
    report_duration(estimated, time.perf_counter() - started, command)
    return status


def run_without_store(mod, out_dir, args) -> int:
    """A study's ``run(out_dir, args)``: every chunk computed in-process, nothing stored."""
    plan = mod.plan(args)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    results, _, _ = compute_parts(plan, None, {}, quiet=True)
    return int(mod.build(out_dir, plan, results, args) or 0)
