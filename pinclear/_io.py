"""Atomic file output: a reader never sees a half-written file.

Everything pinclear writes goes through :func:`atomic_path`: a temporary file in the
target directory (unique name, so concurrent runs do not collide) renamed into place on
success and removed on any error, which is reported as an :class:`OutputError`.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from .errors import OutputError

__all__ = [
    "MANIFEST",
    "Terminated",
    "atomic_path",
    "check_output_dir",
    "check_output_file",
    "foreign_files",
    "inside",
    "save_figure",
    "staged_directory",
    "write_text_atomic",
]


def _without_interrupts(func, *args, **kwargs):
    """``func(*args, **kwargs)`` with Ctrl-C and SIGTERM held off (main thread), so a
    cleanup that removes a partial result cannot itself be left half-done."""
    import signal

    try:
        previous = {sig: signal.signal(sig, signal.SIG_IGN) for sig in (signal.SIGINT, signal.SIGTERM)}
    except ValueError:  # not the main thread: nothing to hold off
        return func(*args, **kwargs)
    try:
        return func(*args, **kwargs)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


class Terminated(KeyboardInterrupt):
    """SIGTERM (``timeout``, ``kill``, a batch scheduler's end of job) during a staged
    write: handled like Ctrl-C, so the staging directory is removed on the way out."""


def _raise_terminated(signum, frame):
    raise Terminated


@contextlib.contextmanager
def _terminate_as_interrupt() -> Iterator[None]:
    """While the block runs (main thread, SIGTERM at its default), SIGTERM raises
    :class:`Terminated` instead of killing the process without any cleanup."""
    import signal

    try:
        installed = signal.getsignal(signal.SIGTERM) == signal.SIG_DFL
        if installed:
            signal.signal(signal.SIGTERM, _raise_terminated)
    except ValueError:  # not the main thread: signals are not ours to handle
        installed = False
    try:
        yield
    finally:
        if installed:
            signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _fsync_dir(directory: Path) -> None:
    """Flush a directory entry to disk (where the platform allows it)."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, *, durable: bool = False) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; rename it onto ``path`` on success.

    The temporary name keeps ``path``'s suffix (matplotlib picks the format from it).
    ``durable=True`` also flushes the file and its directory to disk (``fsync``), so a
    crash right after the rename cannot leave an empty file (results stores).

    Raises:
        OutputError: the directory does not exist or the file cannot be written.
    """
    path = Path(path).expanduser()
    directory = path.parent if str(path.parent) else Path(".")
    if not directory.is_dir():
        raise OutputError(f'cannot write "{path}": directory "{directory}" does not exist')
    if path.is_dir():
        raise OutputError(f'cannot write "{path}": it is a directory; give a file name')
    try:
        fd, name = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=f".tmp{path.suffix}", dir=directory)
    except OSError as exc:
        raise OutputError(f'cannot write "{path}": {exc.strerror or exc}') from None
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        if durable:
            with open(tmp, "rb+") as fh:
                os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
        if durable:
            _fsync_dir(directory)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        if isinstance(exc, OSError):
            raise OutputError(f'cannot write "{path}": {exc.strerror or exc}') from None
        raise


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def save_figure(fig, path: str | os.PathLike, **savefig_kwargs) -> Path:
    """Save a matplotlib figure atomically and close it.

    Raises:
        OutputError: unwritable path, or a file suffix matplotlib cannot write.
    """
    import matplotlib.pyplot as plt

    try:
        with atomic_path(path) as tmp:
            try:
                fig.savefig(tmp, **savefig_kwargs)
            except ValueError as exc:  # unknown format
                raise OutputError(f'cannot write figure "{path}": {exc}') from None
    finally:
        plt.close(fig)
    return Path(path)


# --- study outputs: checked before work, whole after it ---------------------------------

#: File a finished study leaves in its output directory: the command and spec it ran.
MANIFEST = "pinclear-run.json"


def check_output_file(path: str | os.PathLike | None, what: str, *, force: bool = False) -> Path | None:
    """Check that ``path`` can be written, before any computation.

    Raises:
        OutputError: empty path, a directory, a missing parent directory, or an existing
            file without ``force``.
    """
    if path is None:
        return None
    if not str(path).strip():
        raise OutputError(f'{what} "" is empty; give a file name')
    path = Path(path).expanduser()
    if path.is_dir():
        raise OutputError(f'{what} "{path}" is a directory; give a file name')
    _writable_parent(path, f'{what} "{path}"')
    if path.exists() and not force:
        raise OutputError(f'{what} "{path}" exists; pass force=True to overwrite it, or give another name')
    return path


def _writable_parent(path: Path, label: str) -> None:
    """Refuse ``path`` (named ``label`` in the message) when the directory it would be
    written in does not exist or is not writable."""
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise OutputError(f'{label}: directory "{parent}" does not exist')
    if not os.access(parent, os.W_OK):
        raise OutputError(f'{label}: directory "{parent}" is not writable')


def inside(out: Path, name: str, what: str) -> Path:
    """``out / name``, refused when ``name`` is absolute or leaves ``out`` (``../x``).

    Raises:
        OutputError: the path would be outside ``out``.
    """
    if not isinstance(name, str) or not name.strip():
        raise OutputError(f'{what}={name!r} must be a file name inside out="{out}"')
    rel = Path(name)
    if rel.is_absolute() or ".." in rel.parts:
        raise OutputError(
            f'{what}="{name}" would be written outside out="{out}"; give a file name inside it '
            "(no absolute path, no '..')"
        )
    return out / rel


def _manifest(out: Path) -> dict | None:
    import json

    try:
        return json.loads((out / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def check_output_dir(out: str | os.PathLike | None, spec: dict, *, force: bool = False) -> Path:
    """Check a study's ``--out`` directory before any computation.

    An empty or missing directory is fine; an existing result is refused unless
    ``force`` (one line saying whether it was made with the same spec).

    Raises:
        OutputError: empty path, a file, an unwritable parent, or an existing result.
    """
    if out is None or not str(out).strip():
        raise OutputError('out="" is empty; give a directory name')
    out = Path(out).expanduser()
    if out.exists() and not out.is_dir():
        raise OutputError(f'out="{out}" is a file; give a directory (it is created)')
    _writable_parent(out, f'out="{out}"')
    if out.is_dir() and any(out.iterdir()) and not force:
        old = _manifest(out)
        if old is not None and old.get("spec") == _jsonable(spec):
            raise OutputError(
                f'out="{out}" already holds the complete result of this same run; pass force=True '
                "to recompute it, or give another directory"
            )
        kind = "a result made with a different spec" if old is not None else "files not made by this run"
        raise OutputError(
            f'out="{out}" already holds {kind}; pass force=True to replace it, or give another directory'
        )
    return out


def _jsonable(obj):
    import json

    return json.loads(json.dumps(obj, default=str, sort_keys=True))


def _files_under(root: Path) -> list[str]:
    """The files (and symbolic links) under ``root``, as sorted relative POSIX paths."""
    out = []
    for dirpath, dirnames, filenames in os.walk(root):
        base = Path(dirpath)
        names = filenames + [d for d in dirnames if (base / d).is_symlink()]
        out += [(base / n).relative_to(root).as_posix() for n in names]
    return sorted(out)


def foreign_files(out: str | os.PathLike) -> list[str]:
    """The files in ``out`` that pinclear did not write: not listed in its manifest
    (all of them when it has none; none when its manifest predates file lists)."""
    out = Path(out).expanduser()
    if not out.is_dir():
        return []
    old = _manifest(out)
    if old is not None and not isinstance(old.get("files"), list):
        return []
    owned = set(old["files"]) if old is not None else set()
    return [f for f in _files_under(out) if f != MANIFEST and f not in owned]


def _keep_foreign(out: Path, tmp: Path) -> list[str]:
    """Link ``out``'s foreign files into the staging ``tmp`` (same places), so replacing
    ``out`` removes only what pinclear wrote.

    Raises:
        OutputError: a foreign file has the name of one of the new outputs.
    """
    import shutil

    foreign = foreign_files(out)
    clash = [f for f in foreign if (tmp / f).exists() or (tmp / f).is_symlink()]
    if clash:
        raise OutputError(
            f'"{out}" holds files pinclear did not write with the names of its outputs '
            f"({', '.join(clash[:5])}{', ...' if len(clash) > 5 else ''}); move them away and rerun"
        )
    for name in foreign:
        src, dst = out / name, tmp / name
        dst.parent.mkdir(parents=True, exist_ok=True)
        if src.is_symlink():
            os.symlink(os.readlink(src), dst)
            continue
        try:
            os.link(src, dst)
        except OSError:
            shutil.copy2(src, dst)
    return foreign


@contextlib.contextmanager
def staged_directory(out: str | os.PathLike, spec: dict, *, on_kept=None) -> Iterator[Path]:
    """Yield a temporary sibling of ``out`` to write a study into; on success write the
    manifest (the spec and every file written) and rename it onto ``out``, on any error,
    Ctrl-C or SIGTERM (raised as :class:`Terminated` while the block runs) remove it, so
    ``out`` holds the previous complete result or nothing.

    The one overwrite rule of every output directory: replacing ``out`` removes only the
    files pinclear wrote there (its manifest's list); any other file is kept in place
    (``on_kept(names)`` is told which), and one with the name of a new output refuses.
    """
    import json
    import shutil

    out = Path(out).expanduser()
    parent = out.parent if str(out.parent) else Path(".")
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.partial-", dir=parent))
    except OSError as exc:
        raise OutputError(f'cannot create a directory next to "{out}": {exc.strerror or exc}') from None
    with _terminate_as_interrupt():
        try:
            yield tmp
            manifest = {"spec": _jsonable(spec), "files": _files_under(tmp)}
            (tmp / MANIFEST).write_text(
                json.dumps(manifest, indent=2, sort_keys=True) + "\n", encoding="utf-8"
            )
            os.chmod(tmp, 0o755)
            if out.exists():
                kept = _keep_foreign(out, tmp)
                old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=parent))
                os.replace(out, old / "previous")
                try:
                    os.replace(tmp, out)
                except BaseException:
                    os.replace(old / "previous", out)  # put the previous result back
                    raise
                finally:
                    shutil.rmtree(old, ignore_errors=True)
                if kept and on_kept is not None:
                    on_kept(kept)
            else:
                os.replace(tmp, out)
        except BaseException as exc:
            _without_interrupts(shutil.rmtree, tmp, ignore_errors=True)
            if isinstance(exc, OSError) and not isinstance(exc, OutputError):
                raise OutputError(f'cannot write "{out}": {exc.strerror or exc}') from None
            raise
