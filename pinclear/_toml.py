"""TOML reading on every supported Python: ``tomllib`` (3.11+) or its backport ``tomli`` (3.10)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = ["TOMLDecodeError", "load_toml", "loads_toml", "read_toml_text", "tomllib"]

#: The parser's error for invalid TOML.
TOMLDecodeError = tomllib.TOMLDecodeError


def loads_toml(text: str) -> dict[str, Any]:
    """The TOML document ``text`` as a dict (raises :data:`TOMLDecodeError`)."""
    return tomllib.loads(text)


def load_toml(path: str | Path) -> dict[str, Any]:
    """The TOML file ``path`` (UTF-8) as a dict (raises ``OSError`` or :data:`TOMLDecodeError`)."""
    return loads_toml(Path(path).read_text(encoding="utf-8"))


def read_toml_text(path: Path, kind: str, error: type[Exception]) -> str:
    """The text of the TOML file ``path``; ``error`` names it as the ``kind`` file
    (``'clearance file "PATH" cannot be read: ...'``) when it cannot be read or is not UTF-8."""
    try:
        return path.read_text(encoding="utf-8")
    except OSError as exc:
        raise error(f'{kind} file "{path}" cannot be read: {exc.strerror}') from None
    except UnicodeDecodeError:
        raise error(f'{kind} file "{path}" is not UTF-8 text (a TOML file)') from None
