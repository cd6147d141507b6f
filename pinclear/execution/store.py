"""A results store: one file per finished chunk, written atomically, under a spec.

Layout of a store directory::

    OUT/
      store.json            the spec of the run (JSON, written once)
      store.sha256          its SHA-256 (written before it)
      chunks/000012.npz     chunk 12: its arrays and a JSON record (np.savez, no pickle)
      chunks/000012.sha256  the chunk file's SHA-256 (written before the chunk's rename)

Every file is checked against its SHA-256 when read (:func:`check_store` checks a whole
store before a run starts): a damaged file (truncated, overwritten, bit rot) is named in
a :class:`StoreDamagedError` with the way out, and nothing is read from it or copied.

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
import hashlib
import json
import math
import os
import shutil
import tempfile
import zipfile
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .._io import atomic_path
from ..errors import OutputError, PinclearError

__all__ = ["ResultStore", "StoreDamagedError", "StoreMismatchError", "check_store", "spec_difference"]

#: Format of the store (bumped when the layout changes; part of the spec).
STORE_FORMAT = 1
SPEC_FILE = "store.json"
SPEC_SUM = "store.sha256"
CHUNK_DIR = "chunks"


class StoreMismatchError(PinclearError):
    """A results store holds a run with a different spec than the one asked for."""


class StoreDamagedError(OutputError):
    """A file of a results store does not match the checksum recorded when it was written."""


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _sum_file(path: Path) -> Path:
    """The checksum file of a store file (``store.sha256``, ``chunks/000012.sha256``)."""
    return path.with_name(SPEC_SUM) if path.name == SPEC_FILE else path.with_suffix(".sha256")


def _damage(path: Path) -> str | None:
    """Why the store file ``path`` is damaged, or None when it is sound.

    Checked against its recorded SHA-256; a file without one (a store written before
    checksums were kept) is checked by reading it whole (JSON, or the zip's CRCs).
    """
    try:
        recorded = _sum_file(path).read_text(encoding="ascii").strip()
    except FileNotFoundError:
        recorded = None
    except (OSError, ValueError) as exc:
        return f"its checksum file cannot be read: {exc}"
    try:
        if recorded is not None:
            return None if _sha256(path) == recorded else "checksum"
        if path.name == SPEC_FILE:
            json.loads(path.read_text(encoding="utf-8"))
        else:
            with zipfile.ZipFile(path) as zf:
                bad = zf.testzip()
            if bad is not None:
                return f"bad CRC in {bad}"
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        return f"unreadable: {exc}"
    return None


def _damaged_error(store: Path, path: Path, why: str) -> StoreDamagedError:
    if path.name == SPEC_FILE:
        return StoreDamagedError(
            f'the spec of the results store "{store}" is damaged ({why}): "{path}" cannot be trusted; '
            "rerun with force=True to recompute the result, or give another output directory"
        )
    return StoreDamagedError(
        f'chunk {int(path.stem)} of the results store "{store}" is damaged ({why}): remove "{path}" '
        "to recompute that chunk, or rerun with force=True to recompute everything"
    )


def check_store(path: str | os.PathLike) -> None:
    """Check every file of the store at ``path`` against its checksum (reading only).

    Raises:
        StoreDamagedError: the first damaged file, named with the way out.
    """
    path = Path(path)
    files = [path / SPEC_FILE] if (path / SPEC_FILE).exists() else []
    files += sorted((path / CHUNK_DIR).glob("[0-9]*.npz"))
    for file in files:
        why = _damage(file)
        if why is not None:
            raise _damaged_error(path, file, why)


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
            StoreDamagedError: its ``store.json`` does not match its checksum.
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
            why = _damage(spec_file)
            if why is not None:
                raise _damaged_error(path, spec_file, why)
            try:
                stored = json.loads(spec_file.read_text(encoding="utf-8"))
            except (OSError, ValueError) as exc:
                raise StoreMismatchError(
                    f'"{spec_file}" is not a readable pinclear store spec ({exc}); use another results store'
                ) from None
            diff = spec_difference(stored, full)
            if diff is not None:
                raise StoreMismatchError(
                    f'the results store "{path}" holds a different run: {diff}; use another results store '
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
                f"{free / 1e6:.3g} MB free; free some space or use another results store"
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
        """Write ``path`` atomically, its checksum file first (so a file under its final
        name always has its checksum)."""
        with atomic_path(path, durable=True) as tmp:
            with open(tmp, "wb") as fh:
                if arrays is not None:
                    np.savez(fh, **arrays)
                else:
                    fh.write(payload or b"")
            with atomic_path(_sum_file(path), durable=True) as sum_tmp:
                sum_tmp.write_text(_sha256(tmp) + "\n", encoding="ascii")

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
            StoreDamagedError: the chunk file is damaged (checksum) or cannot be read.
        """
        path = self.chunk_path(index)
        why = _damage(path)
        if why is not None:
            raise _damaged_error(self.path, path, why)
        try:
            with np.load(path, allow_pickle=False) as npz:
                arrays = {k[2:]: npz[k] for k in npz.files if k.startswith("a_")}
                record = json.loads(str(npz["record"]))
        except (OSError, ValueError, KeyError, zipfile.BadZipFile) as exc:
            raise _damaged_error(self.path, path, f"unreadable: {exc}") from None
        return arrays, record
