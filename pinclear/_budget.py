"""Memory budget: every grid, region and batch is sized before it is allocated.

A request whose arrays would exceed the budget is refused with a one-line
:class:`MemoryBudgetError` saying how big it would be and what to change, instead of a
numpy ``MemoryError`` traceback or the kernel's OOM killer.

The budget is, in order of precedence:

1. :func:`memory_budget` ``override`` (the CLI's ``--memory-budget``),
2. the environment variable ``PINCLEAR_MEMORY_BUDGET`` (bytes, or with a suffix
   ``k``, ``M``, ``G``, ``T``: ``"512M"``, ``"2G"``),
3. :data:`DEFAULT_FRACTION` of the machine's available memory (``MemAvailable`` of
   ``/proc/meminfo``, else ``os.sysconf`` physical pages), else 2 GiB.
"""

from __future__ import annotations

import contextlib
import contextvars
import os
import re
from collections.abc import Iterator

from .errors import InvalidParameterError

__all__ = [
    "DEFAULT_FRACTION",
    "ENV_VAR",
    "MemoryBudgetError",
    "available_memory",
    "check_budget",
    "format_bytes",
    "memory_budget",
    "parse_bytes",
    "use_budget",
]

#: Environment variable holding the budget (bytes, or ``512M``, ``2G``, ...).
ENV_VAR = "PINCLEAR_MEMORY_BUDGET"

#: Share of the available memory one request may use by default.
DEFAULT_FRACTION = 0.5

_FALLBACK = 2 * 1024**3
_OVERRIDE: contextvars.ContextVar[int | None] = contextvars.ContextVar("pinclear_budget", default=None)
_UNITS = {"": 1, "b": 1, "k": 1024, "m": 1024**2, "g": 1024**3, "t": 1024**4}


class MemoryBudgetError(InvalidParameterError):
    """A request would need more memory than the budget allows."""


def parse_bytes(text: str, what: str = ENV_VAR) -> int:
    """``"512M"`` -> 536870912; plain integers are bytes (suffixes are powers of 1024).

    Raises:
        InvalidParameterError: not a positive size.
    """
    m = re.fullmatch(r"\s*([0-9]+(?:\.[0-9]*)?(?:[eE][0-9]+)?)\s*([kKmMgGtT]?)(?:i?[bB])?\s*", str(text))
    if not m:
        raise InvalidParameterError(
            f"{what}={text!r} is not a memory size; give bytes or a number with k/M/G/T, e.g. 512M or 2G"
        )
    value = float(m.group(1)) * _UNITS[m.group(2).lower()]
    if not value >= 1:
        raise InvalidParameterError(f"{what}={text!r} must be a positive memory size, e.g. 512M or 2G")
    return int(value)


def format_bytes(n: float) -> str:
    """``1.5e9`` -> ``"1.4 GiB"``."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.3g} {unit}"
        n /= 1024.0
    return f"{n:.3g} PiB"  # pragma: no cover


def available_memory() -> int:
    """Bytes of memory available to a new allocation (best effort)."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return _FALLBACK


def memory_budget(override: int | str | None = None) -> int:
    """The memory budget in bytes (see the module docstring for the precedence)."""
    if override is not None:
        return parse_bytes(override, "memory_budget") if isinstance(override, str) else int(override)
    scoped = _OVERRIDE.get()
    if scoped is not None:
        return int(scoped)
    env = os.environ.get(ENV_VAR)
    if env:
        return parse_bytes(env)
    return max(1, int(DEFAULT_FRACTION * available_memory()))


def check_budget(nbytes: float, what: str, hint: str, *, budget: int | None = None) -> None:
    """Refuse a request of ``nbytes`` above the budget.

    Args:
        nbytes: Estimated bytes the request would allocate.
        what: What is being sized, e.g. ``"a joint grid of 8**7 = 2097152 poses"``.
        hint: What to change, e.g. ``"lower --joint-grid"``.
        budget: Bytes allowed (default :func:`memory_budget`).

    Raises:
        MemoryBudgetError: ``nbytes`` exceeds the budget.
    """
    limit = memory_budget() if budget is None else int(budget)
    if nbytes > limit:
        raise MemoryBudgetError(
            f"{what} would need about {format_bytes(nbytes)}, above the memory budget of "
            f"{format_bytes(limit)}; {hint} (or raise the budget with {ENV_VAR})"
        )


@contextlib.contextmanager
def use_budget(budget: int | str | None) -> Iterator[None]:
    """Within the block, :func:`memory_budget` is ``budget`` (None: unchanged)."""
    if budget is None:
        yield
        return
    token = _OVERRIDE.set(memory_budget(budget))
    try:
        yield
    finally:
        _OVERRIDE.reset(token)
