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

__all__ = ["atomic_path", "save_figure", "write_text_atomic"]


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; rename it onto ``path`` on success.

    The temporary name keeps ``path``'s suffix (matplotlib picks the format from it).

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
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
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
