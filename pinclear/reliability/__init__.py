"""Reliability methods: every one maps a limit state to a :class:`ReliabilityResult`.

Methods are registered by name and imported lazily; each takes the limit state
first and keyword options after it.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

from ..errors import ReliabilityError
from .result import DesignPoint, Diagnostics, ReliabilityResult

__all__ = [
    "METHODS",
    "DesignPoint",
    "Diagnostics",
    "ReliabilityResult",
    "available_methods",
    "estimate",
    "get_method",
]

#: Method name -> ``module:function`` (relative to this package).
METHODS: dict[str, str] = {
    "mc": "mc:monte_carlo",
    "form": "form:form",
    "sorm": "sorm:sorm",
    "is": "importance:importance_sampling",
    "exact": "exact:conditional_exact",
}


def get_method(name: str) -> Callable[..., ReliabilityResult]:
    """The function implementing method ``name``.

    Raises:
        ReliabilityError: unknown name, or a method whose module is not available.
    """
    if name not in METHODS:
        raise ReliabilityError(f'method "{name}" is not a reliability method; valid: {sorted(METHODS)}')
    module, func = METHODS[name].split(":")
    try:
        mod = importlib.import_module(f"{__name__}.{module}")
    except ModuleNotFoundError as exc:
        if exc.name and exc.name.startswith(__name__):
            raise ReliabilityError(f'method "{name}" is not available in this build') from None
        raise
    return getattr(mod, func)


def available_methods() -> list[str]:
    """Names of the methods importable in this installation."""
    out = []
    for name in METHODS:
        try:
            get_method(name)
        except ReliabilityError:
            continue
        out.append(name)
    return out


def estimate(limit_state, method: str = "mc", **options) -> ReliabilityResult:
    """Run reliability method ``method`` on ``limit_state`` with ``options``."""
    return get_method(method)(limit_state, **options)
