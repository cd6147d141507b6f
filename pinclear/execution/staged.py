"""A run's outputs built from its results stores: resumed when partial, rebuilt when complete.

What ``pinclear sweep --out``, ``pinclear gri --out`` and ``pinclear paper`` share. A run
keeps its chunks in one :class:`~pinclear.execution.ResultStore` per part (``sweep``,
``gri``, a study's ``maps``, ...) under a work directory, and builds its files (CSV,
JSON, figures) from them:

* ``OUT`` missing or empty: the chunks go to ``OUT.partial/<part>/``; an interrupted run
  leaves them there and the same command resumes from them;
* ``OUT`` holds the complete result of the same spec: its outputs are rebuilt from
  ``OUT/store/<part>/`` (no chunk is recomputed; a lost chunk file is recomputed beside
  ``OUT``, in ``OUT.partial``);
* ``OUT`` (or ``OUT.partial``) made with another spec: refused in one line naming the
  first difference, unless ``force`` (which recomputes everything).

The outputs are written into a staging sibling of ``OUT`` with the stores beside them
(``OUT/store``, hard links of the chunk files) and renamed into place at the end
(:func:`pinclear._io.staged_directory`), so ``OUT`` is always a previous complete result
or nothing; files in ``OUT`` that pinclear did not write (not in its manifest) are kept.
:func:`output_target` decides (reading only, before any work): it refuses at once an
``OUT`` another run holds (:mod:`pinclear._lock`) and a store with a damaged file
(:func:`~pinclear.execution.store.check_store`: named, with the way out, nothing copied);
:func:`run_staged` runs, holding ``OUT``'s lock. A part store's ``store.json`` holds the run's spec under
:data:`RUN_KEY` (``pinclear paper``'s stores under ``"paper"``).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

from .._io import MANIFEST, check_output_dir, staged_directory
from .._lock import check_unlocked, output_lock
from ..errors import OutputError
from .store import SPEC_FILE, ResultStore, check_store, spec_difference

__all__ = [
    "RUN_KEY",
    "STORE_DIR",
    "Target",
    "chunks_done",
    "output_target",
    "partial_dir",
    "run_staged",
]

#: Subdirectory of ``OUT`` holding the part stores of a complete result.
STORE_DIR = "store"
#: Key of the run's spec in a part store's spec (``pinclear paper`` uses ``"paper"``).
RUN_KEY = "run"
_SPEC_KEYS = (RUN_KEY, "paper")


@dataclass(frozen=True)
class Target:
    """Where a run's chunks and outputs go.

    Attributes:
        out: The output directory.
        work: Directory of the part stores used by this run.
        mode: ``"fresh"``, ``"resume"`` (``OUT.partial`` of the same spec) or
            ``"rebuild"`` (``OUT/store`` of a complete result of the same spec).
        discard: ``OUT.partial`` of an earlier run to delete first (``force``).
    """

    out: Path
    work: Path
    mode: str
    discard: bool = False

    @property
    def stored(self) -> Path | None:
        """The part stores this run can read before it starts (None: it reads none)."""
        return None if self.discard else self.work


def partial_dir(out: Path) -> Path:
    """``OUT.partial``: the stores of an unfinished run (kept for resuming)."""
    return out.with_name(out.name + ".partial")


def _stored_spec(work: Path) -> dict | None:
    """The run spec recorded in the part stores under ``work`` (None: no store)."""
    for spec_file in sorted(work.glob(f"*/{SPEC_FILE}")):
        with contextlib.suppress(OSError, ValueError):
            stored = json.loads(spec_file.read_text(encoding="utf-8"))
            for key in _SPEC_KEYS:
                if isinstance(stored, dict) and key in stored:
                    return stored[key]
    return None


def output_target(out, spec: dict, *, force: bool) -> Target:
    """Decide, before any work and without writing, what a run does with ``out``.

    Raises:
        OutputError: a bad path, or an existing result (or partial run) with another spec
            or not made by pinclear, without ``force``.
        OutputLockedError: another run holds ``out`` (named by its PID).
        StoreDamagedError: a file of the stores to be read is damaged.
    """
    out = check_output_dir(out, spec, force=True)  # the path checks; what is inside is ours to judge
    check_unlocked(out)
    target = _decide(out, spec, force=force)
    if target.stored is not None and target.stored.is_dir():
        for store in sorted(target.stored.iterdir()):
            if store.is_dir():
                check_store(store)
    return target


def _decide(out: Path, spec: dict, *, force: bool) -> Target:
    partial = partial_dir(out)
    if partial.exists() and not partial.is_dir():
        raise OutputError(f'"{partial}" is a file; move it away (pinclear keeps an unfinished run there)')
    if force:
        return Target(out, partial, "fresh", discard=partial.exists())
    if out.is_dir() and any(out.iterdir()):
        try:
            old = json.loads((out / MANIFEST).read_text(encoding="utf-8"))["spec"]
        except (OSError, ValueError, KeyError, TypeError):
            raise OutputError(
                f'out="{out}" already holds files not made by pinclear; pass force=True to write the '
                "result among them (they are kept), or give another directory"
            ) from None
        diff = spec_difference(old, spec)
        if diff is not None:
            raise OutputError(
                f'out="{out}" holds a result made with a different spec ({diff}); pass force=True to '
                "replace it, or give another directory"
            )
        if not (out / STORE_DIR).is_dir():
            raise OutputError(
                f'out="{out}" already holds the complete result of this same run, without a results '
                "store to rebuild it from; pass force=True to recompute it, or give another directory"
            )
        return Target(out, out / STORE_DIR, "rebuild")
    if partial.is_dir() and any(partial.iterdir()):
        old = _stored_spec(partial)
        diff = "it holds no pinclear store" if old is None else spec_difference(old, spec)
        if diff is not None:
            raise OutputError(
                f'"{partial}" holds an unfinished run of another spec ({diff}); pass force=True to '
                f'discard it, or give another directory than out="{out}"'
            )
        return Target(out, partial, "resume")
    return Target(out, partial, "fresh")


def chunks_done(work: Path | None, part: str, n_chunks: int | None = None) -> tuple[int, int | None]:
    """``(chunks stored, chunks of the part)`` of the store ``work/part`` (reading only).

    ``n_chunks`` None: the count its ``store.json`` records (None when it has none).
    """
    if work is None:
        return 0, n_chunks
    path = work / part
    if n_chunks is None:
        try:
            n_chunks = int(json.loads((path / SPEC_FILE).read_text(encoding="utf-8"))["n_chunks"])
        except (OSError, ValueError, KeyError, TypeError):
            return 0, None
    return len(ResultStore(path, {}, n_chunks).done()), n_chunks


def _complete(work: Path, parts: Mapping[str, int | None]) -> bool:
    for name, n in parts.items():
        done, total = chunks_done(work, name, n)
        if total is None or done < total:
            return False
    return True


def _kept(work: Path, parts: Mapping[str, int | None]) -> int:
    return sum(chunks_done(work, name, n)[0] for name, n in parts.items()) if work.is_dir() else 0


def _link_tree(src: Path, dst: Path) -> None:
    """Copy ``src`` to ``dst`` as hard links (chunk files are never changed in place)."""

    def link(a, b):
        try:
            os.link(a, b)
        except OSError:
            shutil.copy2(a, b)

    shutil.copytree(src, dst, copy_function=link)


def _say(quiet: bool, text: str) -> None:
    if not quiet:
        print(text, file=sys.stderr)


def run_staged(
    target: Target,
    spec: dict,
    parts: Mapping[str, int | None],
    compute: Callable[[Path], tuple[object, int, int]],
    build: Callable[[Path, object], int | None],
    *,
    command: str,
    quiet: bool = False,
) -> int:
    """Compute (or read) a run's chunks and build its outputs into ``target.out``.

    Args:
        target: From :func:`output_target` (called before any work).
        spec: The run's spec (written to ``OUT``'s manifest).
        parts: Part store name -> its chunk count (None: the count its store records).
        compute: ``compute(work)`` -> ``(results, chunks computed, chunks read)``, with
            the part stores under ``work`` (``work/<part>``).
        build: ``build(staging_dir, results)`` writes the outputs; returns an exit status.
        command: For messages (``"sweep"``, ``"paper 3r"``).
        quiet: No messages on stderr (but the Ctrl-C one).

    Returns:
        ``build``'s status.
    """
    with output_lock(target.out, command=command):
        mode, computed, resumed, status = _run_locked(target, spec, parts, compute, build, command, quiet)
    what = "rebuilt from its results store" if mode == "rebuild" else "written"
    _say(quiet, f"pinclear {command}: {target.out} {what}: {computed} chunks computed, {resumed} read")
    return status


def _run_locked(target: Target, spec, parts, compute, build, command: str, quiet: bool):
    work = target.work
    if target.discard:
        _say(quiet, f"pinclear {command}: forced: discarding the unfinished run in {work}")
        shutil.rmtree(work)
    elif target.mode == "rebuild" and not _complete(work, parts):
        # a chunk file of the complete result is gone: recompute it beside OUT, not inside it
        target = Target(target.out, partial_dir(target.out), "resume")
        if not target.work.exists():
            _link_tree(work, target.work)
        work = target.work
    if target.mode == "resume":
        _say(
            quiet, f"pinclear {command}: resuming from {work} ({_kept(work, parts)} chunks already finished)"
        )
    created = not work.exists()

    def kept(names):
        shown = ", ".join(names[:5]) + (", ..." if len(names) > 5 else "")
        _say(
            quiet,
            f"pinclear {command}: kept {len(names)} files pinclear did not write in {target.out}: {shown}",
        )

    try:
        with staged_directory(target.out, spec, on_kept=kept) as tmp:
            results, computed, resumed = compute(work)
            _link_tree(work, tmp / STORE_DIR)
            status = int(build(tmp, results) or 0)
    except BaseException as exc:
        n_kept = _kept(work, parts)
        if not n_kept and created:
            shutil.rmtree(work, ignore_errors=True)
        elif isinstance(exc, KeyboardInterrupt) and target.mode != "rebuild":
            _say(False, f"pinclear {command}: {n_kept} finished chunks kept in {work}; rerun to resume")
        raise
    if target.mode != "rebuild":
        shutil.rmtree(work, ignore_errors=True)
    return target.mode, computed, resumed, status
