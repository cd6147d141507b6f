"""A results store: one file per finished chunk, written atomically, under a spec.

Layout of a store directory::

    OUT/
      store.json            the spec of the run (JSON, written once)
      chunks/000012.npz     chunk 12: its arrays and a JSON record (np.savez, no pickle)

Each chunk file is written to a temporary name in ``chunks/``, flushed to disk
(``fsync``) and renamed onto its final name, so a reader sees either the whole chunk or
no chunk: a crash, a Ctrl-C or a full disk never leaves a corrupt chunk under a final
name. Rerunning into the same directory resumes: the finished chunks are read, not
recomputed. A different spec is refused (:class:`StoreMismatchError`) with a message
naming the first value that differs.

Why ``.npz`` and not Parquet or Zarr: a chunk holds a few small arrays of different
shapes (per-pose ``p_f``, a blocks x poses count table) and a record of scalars;
``np.savez`` writes them in one zip with CRCs and ``np.load(allow_pickle=False)`` reads
them back exactly (float64 bits preserved) without running code. Atomicity comes from
one rename per chunk, which Parquet or Zarr would need just the same; neither would add
safety, and pyarrow (~100 MB) or zarr would become a requirement of every worker.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import tempfile
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .._io import atomic_path
from ..errors import OutputError, PinclearError

__all__ = ["ResultStore", "StoreMismatchError", "spec_difference"]

#: Format of the store (bumped when the layout changes; part of the spec).
STORE_FORMAT = 1
SPEC_FILE = "store.json"
CHUNK_DIR = "chunks"


class StoreMismatchError(PinclearError):
    """A results store holds a run with a different spec than the one asked for."""


def _canonical(obj):
    """JSON-ready copy of ``obj`` (tuples as lists, numpy scalars as Python numbers)."""
    if isinstance(obj, Mapping):
        return {str(k): _canonical(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_canonical(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _canonical(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    if isinstance(obj, float) and not math.isfinite(obj):
        return repr(obj)
    return obj


def _flatten(obj, prefix: str = "") -> dict:
    if isinstance(obj, dict):
        out = {}
        for k, v in obj.items():
            out.update(_flatten(v, f"{prefix}.{k}" if prefix else k))
        return out
    return {prefix: obj}


def spec_difference(stored: Mapping, wanted: Mapping) -> str | None:
    """The first difference between two specs, in words, or None when equal."""
    a, b = _flatten(_canonical(stored)), _flatten(_canonical(wanted))
    keys = sorted(set(a) | set(b))
    diffs = [k for k in keys if a.get(k, "(absent)") != b.get(k, "(absent)")]
    if not diffs:
        return None

    def show(v):
        text = json.dumps(v)
        return text if len(text) <= 60 else text[:57] + "..."

    k = diffs[0]
    more = f" (and {len(diffs) - 1} more: {', '.join(diffs[1:4])}{', ...' if len(diffs) > 4 else ''})"
    return (
        f"{k} is {show(a.get(k, '(absent)'))} there but {show(b.get(k, '(absent)'))} here"
        f"{more if len(diffs) > 1 else ''}"
    )


class ResultStore:
    """The chunks of one run under ``path``, bound to its spec.

    Use :meth:`open`: it creates the directory (or checks the spec of an existing
    one) and checks that the directory can be written before any work starts.
    """

    def __init__(self, path: Path, spec: dict, n_chunks: int):
        self.path = path
        self.spec = spec
        self.n_chunks = n_chunks

    @classmethod
    def open(cls, path: str | os.PathLike, spec: Mapping, n_chunks: int, *, bytes_per_chunk: int = 0):
        """Open (create or resume) the store at ``path`` for a run of ``n_chunks`` chunks.

        Args:
            path: Store directory (created if missing).
            spec: Everything that determines the result (JSON-serialisable).
            n_chunks: Chunks in the run.
            bytes_per_chunk: Estimated size of a chunk file, for the free-space check.

        Raises:
            StoreMismatchError: the directory holds a run with another spec.
            OutputError: the directory cannot be created or written, or the disk has
                less free space than the run needs.
        """
        path = Path(path).expanduser()
        full = {"store_format": STORE_FORMAT, **_canonical(dict(spec)), "n_chunks": int(n_chunks)}
        try:
            (path / CHUNK_DIR).mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f'cannot create the results store "{path}": {exc.strerror or exc}') from None
        spec_file = path / SPEC_FILE
        if spec_file.exists():
            try:
                stored = json.loads(spec_file.read_text(encoding="utf-8"))
            except (OSError, ValueError) as exc:
                raise StoreMismatchError(
                    f'"{spec_file}" is not a readable pinclear store spec ({exc}); use another --out'
                ) from None
            diff = spec_difference(stored, full)
            if diff is not None:
                raise StoreMismatchError(
                    f'the results store "{path}" holds a different run: {diff}; use another --out '
                    "or delete it to start over"
                )
        store = cls(path, full, int(n_chunks))
        for stale in (path / CHUNK_DIR).glob(".*.tmp*"):  # left by a run killed mid-write
            with contextlib.suppress(OSError):
                stale.unlink()
        store._check_writable(bytes_per_chunk * max(0, n_chunks - len(store.done())))
        if not spec_file.exists():
            store._write_atomic(spec_file, json.dumps(full, indent=1, sort_keys=True).encode())
        return store

    def _check_writable(self, need_bytes: int) -> None:
        directory = self.path / CHUNK_DIR
        try:
            fd, name = tempfile.mkstemp(prefix=".probe.", dir=directory)
            os.close(fd)
            os.unlink(name)
        except OSError as exc:
            raise OutputError(
                f'cannot write to the results store "{self.path}": {exc.strerror or exc}'
            ) from None
        free = shutil.disk_usage(directory).free
        if need_bytes > free:
            raise OutputError(
                f'the results store "{self.path}" needs about {need_bytes / 1e6:.3g} MB but its disk has '
                f"{free / 1e6:.3g} MB free; free some space or use another --out"
            )

    def chunk_path(self, index: int) -> Path:
        """File of chunk ``index``."""
        return self.path / CHUNK_DIR / f"{index:06d}.npz"

    def done(self) -> set[int]:
        """Indices of the chunks already stored."""
        out = set()
        for p in (self.path / CHUNK_DIR).glob("[0-9]*.npz"):
            with contextlib.suppress(ValueError):
                index = int(p.stem)
                if 0 <= index < self.n_chunks:
                    out.add(index)
        return out

    def _write_atomic(self, path: Path, payload: bytes | None = None, arrays: dict | None = None) -> None:
        with atomic_path(path, durable=True) as tmp, open(tmp, "wb") as fh:
            if arrays is not None:
                np.savez(fh, **arrays)
            else:
                fh.write(payload)

    def write(self, index: int, arrays: Mapping[str, np.ndarray], record: Mapping) -> None:
        """Store chunk ``index``: its arrays and a JSON record (atomically).

        Raises:
            OutputError: the chunk cannot be written (no chunk file is left behind).
        """
        payload = {f"a_{k}": np.asarray(v) for k, v in arrays.items()}
        payload["record"] = np.array(json.dumps(_canonical(dict(record))))
        self._write_atomic(self.chunk_path(index), arrays=payload)

    def read(self, index: int) -> tuple[dict[str, np.ndarray], dict]:
        """``(arrays, record)`` of stored chunk ``index``.

        Raises:
            OutputError: the chunk file cannot be read.
        """
        path = self.chunk_path(index)
        try:
            with np.load(path, allow_pickle=False) as npz:
                arrays = {k[2:]: npz[k] for k in npz.files if k.startswith("a_")}
                record = json.loads(str(npz["record"]))
        except (OSError, ValueError, KeyError) as exc:
            raise OutputError(
                f'chunk file "{path}" cannot be read ({exc}); delete it and rerun to recompute it'
            ) from None
        return arrays, record
