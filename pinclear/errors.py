"""Exceptions raised by pinclear.

Every error derives from :class:`PinclearError`, and every message names the bad value
and says what would have been valid.
"""

from __future__ import annotations

from collections.abc import Iterable

__all__ = [
    "BadConfigurationError",
    "BadRegionError",
    "ClearanceSpecError",
    "ClosedChainError",
    "InvalidParameterError",
    "MechanismError",
    "NotSerialError",
    "OutputError",
    "PinclearError",
    "ReliabilityError",
    "UnknownFrameError",
    "UnknownJointError",
    "UnknownRobotError",
    "UnsupportedJointError",
    "UrdfError",
    "VisualizationError",
]


def close_matches(name: str, names: Iterable[str], n: int = 3) -> list[str]:
    """Up to ``n`` of ``names`` closest to ``name`` (difflib; case-insensitive), best first."""
    names = list(names)
    lower: dict[str, str] = {}
    for k in names:
        lower.setdefault(k.lower(), k)
    import difflib

    hits = difflib.get_close_matches(name.lower(), list(lower), n=n, cutoff=0.6)
    return [lower[h] for h in hits]


def _listing(names: Iterable[str], limit: int = 40, near: str | None = None) -> str:
    """``['a', 'b', ...]`` (at most ``limit`` shown); with ``near``, the names closest to it
    first."""
    names = list(names)
    if near is not None:
        hits = close_matches(near, names)
        names = hits + [n for n in names if n not in hits]
    shown = ", ".join(repr(n) for n in names[:limit])
    if len(names) > limit:
        shown += f", ... ({len(names) - limit} more)"
    return f"[{shown}]"


def did_you_mean(name: str, names: Iterable[str]) -> str:
    """``"did you mean 'ur5' or 'ur3'? "`` (the close matches of ``name``), or ``""``."""
    hits = close_matches(name, names)
    return "did you mean " + " or ".join(repr(h) for h in hits) + "? " if hits else ""


class PinclearError(Exception):
    """Root of every error pinclear raises on purpose."""


class InvalidParameterError(PinclearError, ValueError):
    """A numeric parameter is out of its valid range (e.g. ``e_max <= 0``)."""


class UrdfError(PinclearError):
    """A URDF file is missing or does not parse into a Pinocchio model."""


class UnknownRobotError(PinclearError):
    """A short robot name is neither a file nor a known example-robot-data robot."""

    def __init__(self, name: str, known: Iterable[str]):
        super().__init__(
            f'"{name}" is neither a URDF file nor a known robot name; '
            f"{did_you_mean(name, known)}known names are {_listing(sorted(known), near=name)}"
        )


class UnknownFrameError(PinclearError):
    """A frame name is not a frame of the model."""

    def __init__(self, name: str, valid: Iterable[str]):
        valid = list(valid)
        super().__init__(
            f'Frame "{name}" is not a frame of the model; {did_you_mean(name, valid)}'
            f"valid frames: {_listing(valid, near=name)}"
        )


class UnknownJointError(PinclearError):
    """A joint name is not a joint of the model."""

    def __init__(self, name: str, valid: Iterable[str], what: str = "model"):
        valid = list(valid)
        super().__init__(
            f'Joint "{name}" is not a joint of the {what}; {did_you_mean(name, valid)}'
            f"valid joints: {_listing(valid, near=name)}"
        )


class UnsupportedJointError(PinclearError):
    """A joint type has no clearance model (e.g. a spherical or free-flyer joint)."""


class BadConfigurationError(PinclearError, ValueError):
    """A configuration vector has the wrong length or non-finite entries."""


class ClearanceSpecError(PinclearError, ValueError):
    """A clearance specification (Python or TOML) is malformed."""


class MechanismError(PinclearError):
    """A mechanism description is inconsistent."""


class NotSerialError(MechanismError):
    """A closed-chain mechanism was given to a serial-only code path."""


class ClosedChainError(MechanismError):
    """A loop closure cannot be built or a configuration cannot be assembled."""


class ReliabilityError(PinclearError):
    """A reliability method cannot run on the given problem."""


class BadRegionError(PinclearError, ValueError):
    """A workspace region is empty, degenerate or out of reach."""


class OutputError(PinclearError):
    """A result file cannot be written (missing directory, permissions, format)."""


class VisualizationError(PinclearError):
    """The viewer cannot be reached or the scene cannot be written."""
