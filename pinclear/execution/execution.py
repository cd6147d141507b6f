"""Where and how a many-evaluation run executes: one value instead of five arguments."""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from concurrent.futures import Executor
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from ..errors import InvalidParameterError

__all__ = ["EXECUTION_FIELDS", "Execution", "IN_PROCESS", "refuse_execution_keywords"]


def _store_directory(store: object) -> Path | None:
    """``store`` as the directory of a results store (None: no store).

    Raises:
        InvalidParameterError: ``store`` is not a path (a ``str`` or ``os.PathLike``).
    """
    if store is None:
        return None
    if isinstance(store, bool) or not isinstance(store, (str, os.PathLike)):
        raise InvalidParameterError(
            f"store={store!r} ({type(store).__name__}) is not valid; valid: the directory of a "
            "results store as a str or os.PathLike (opened by the run under its own spec), or None"
        )
    if isinstance(store, str) and not store.strip():
        raise InvalidParameterError("store='' is not valid; valid: a non-empty directory path, or None")
    return Path(store)


@dataclass(frozen=True)
class Execution:
    """How a run's chunks execute.

    Attributes:
        executor: A ``concurrent.futures.Executor``, or None.
        client: A ``distributed.Client``, or None (at most one of ``executor``/``client``).
        chunk_size: Items per chunk, or None for the command's default.
        store: The directory of a results store that keeps finished chunks (a rerun
            resumes from it; the run opens it as a
            :class:`~pinclear.execution.ResultStore` under its own spec), given as a
            ``str`` or ``os.PathLike`` and kept as a :class:`~pathlib.Path`; or None.
        store_spec: Extra entries of the store's spec (a changed spec is refused), or None.
        progress: ``progress(done, total)`` called as chunks finish, or None.

    Raises:
        InvalidParameterError: both an executor and a client, or a ``store`` that is
            not a path.
    """

    executor: Executor | None = None
    client: Any | None = None
    chunk_size: int | None = None
    store: str | os.PathLike[str] | None = None
    store_spec: Mapping[str, Any] | None = None
    progress: Callable[[int, int], None] | None = None

    def __post_init__(self) -> None:
        if self.executor is not None and self.client is not None:
            raise InvalidParameterError(
                "Execution takes an executor or a Dask client, not both; pass one of them"
            )
        object.__setattr__(self, "store", _store_directory(self.store))

    @property
    def distributed(self) -> bool:
        """True when chunks leave this process (an executor or a Dask client)."""
        return self.executor is not None or self.client is not None

    def with_(self, **changes: Any) -> Execution:
        """A copy with some fields replaced."""
        return replace(self, **changes)


IN_PROCESS = Execution()

#: The fields of an :class:`Execution`, which a run takes only inside ``execution=``.
EXECUTION_FIELDS = ("executor", "client", "chunk_size", "store", "store_spec")


def refuse_execution_keywords(function: str, options: Mapping[str, Any]) -> None:
    """Refuse an :class:`Execution` field among the ``**options`` of ``function``.

    A function that forwards ``**options`` (to a reliability method, a simulation)
    would otherwise pass ``executor=`` or ``store=`` on, far from the call that gave it.

    Raises:
        TypeError: ``options`` holds one of :data:`EXECUTION_FIELDS`, named with the
            ``execution=Execution(...)`` that takes it.
    """
    given = [k for k in EXECUTION_FIELDS if k in options]
    if given:
        inside = ", ".join(f"{k}=..." for k in given)
        raise TypeError(
            f"{function}() got an unexpected keyword argument {given[0]!r}; "
            f"pass execution=Execution({inside}) (pinclear.execution.Execution)"
        )
