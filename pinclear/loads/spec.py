"""The load spec: gravity, a payload, an external wrench, joint velocities and accelerations.

A :class:`LoadSpec` says what loads the joints (CONVENTIONS 9): gravity on the link
inertias of the URDF (on by default, ``(0, 0, -9.81)`` m/s^2 in the base frame), a
:class:`Payload` (mass, centre of mass and optional inertia on a frame), an
:class:`ExternalWrench` on a frame, and joint velocities ``v`` and accelerations
``a`` (default zero: static equilibrium). SI units; in TOML (``[load]`` table, see
:func:`parse_load_toml`) only keys ending in ``_deg`` are in degrees.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from .._toml import read_toml_text, tomllib
from .errors import LoadSpecError

__all__ = [
    "LINK_INERTIAS",
    "STANDARD_GRAVITY",
    "ExternalWrench",
    "LoadSpec",
    "Payload",
    "load_load_toml",
    "parse_load_toml",
    "parse_payload",
]

#: Gravity of Pinocchio's default model, in the base frame [m/s^2].
STANDARD_GRAVITY = (0.0, 0.0, -9.81)

#: Where the links' inertias come from: the URDF, or nowhere (only the payload and the
#: external wrench load the joints; for URDFs without inertias such as the paper's 3R).
LINK_INERTIAS = ("urdf", "none")
LinkInertias = Literal["urdf", "none"]
WrenchReference = Literal["local", "world"]


def _vector(name: str, value, length: int | None = 3) -> tuple[float, ...]:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise LoadSpecError(f"{name}={value!r} must be a list of numbers") from None
    if arr.ndim != 1 or (length is not None and arr.size != length):
        want = f"{length} numbers" if length is not None else "a 1-D list of numbers"
        raise LoadSpecError(f"{name}={value!r} must be {want}")
    if not np.all(np.isfinite(arr)) or any(isinstance(v, bool) for v in np.atleast_1d(value)):
        raise LoadSpecError(f"{name}={value!r} must be finite numbers")
    return tuple(float(v) for v in arr)


@dataclass(frozen=True)
class Payload:
    """A rigid payload fixed to a frame.

    Attributes:
        mass: Mass [kg], > 0.
        frame: Name of the Pinocchio frame it is fixed to (e.g. the tool frame).
        com: Centre of mass in the frame's axes, from its origin [m].
        inertia: Rotational inertia about the centre of mass in the frame's axes,
            ``(Ixx, Iyy, Izz, Ixy, Ixz, Iyz)`` [kg m^2]; None: a point mass.
    """

    mass: float
    frame: str
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    inertia: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        m = self.mass
        if (
            isinstance(m, bool)
            or not isinstance(m, (int, float, np.floating))
            or not (math.isfinite(m) and m > 0)
        ):
            raise LoadSpecError(f"payload mass={m!r} must be a positive finite number [kg]")
        object.__setattr__(self, "mass", float(m))
        if not isinstance(self.frame, str) or not self.frame:
            raise LoadSpecError(f"payload frame={self.frame!r} must be a frame name")
        object.__setattr__(self, "com", _vector("payload com", self.com))
        if self.inertia is not None:
            inertia = _vector("payload inertia", self.inertia, 6)
            mat = _inertia_matrix(inertia)
            if np.linalg.eigvalsh(mat)[0] < -1e-12 * max(1.0, abs(mat).max()):
                raise LoadSpecError(f"payload inertia={list(inertia)} must be positive semi-definite")
            object.__setattr__(self, "inertia", inertia)

    def inertia_matrix(self) -> np.ndarray:
        """``(3, 3)`` rotational inertia about the centre of mass (zero for a point mass)."""
        return np.zeros((3, 3)) if self.inertia is None else _inertia_matrix(self.inertia)


def _inertia_matrix(v) -> np.ndarray:
    ixx, iyy, izz, ixy, ixz, iyz = v
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


@dataclass(frozen=True)
class ExternalWrench:
    """A wrench the environment applies on a frame's body, at the frame's origin.

    Attributes:
        frame: Name of the Pinocchio frame.
        force: Force [N].
        moment: Moment about the frame origin [N m].
        reference: Axes of ``force`` and ``moment``: ``"local"`` (the frame's) or
            ``"world"`` (the base frame's, at the frame origin).
    """

    frame: str
    force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    moment: tuple[float, float, float] = (0.0, 0.0, 0.0)
    reference: WrenchReference = "local"

    def __post_init__(self) -> None:
        if not isinstance(self.frame, str) or not self.frame:
            raise LoadSpecError(f"wrench frame={self.frame!r} must be a frame name")
        object.__setattr__(self, "force", _vector("wrench force", self.force))
        object.__setattr__(self, "moment", _vector("wrench moment", self.moment))
        if self.reference not in ("local", "world"):
            raise LoadSpecError(
                f"wrench reference={self.reference!r} is not valid; valid: ['local', 'world']"
            )


@dataclass(frozen=True)
class LoadSpec:
    """What loads the joints (CONVENTIONS 9).

    Attributes:
        gravity: Gravity acceleration in the base frame [m/s^2]; ``(0, 0, 0)`` turns it off.
        link_inertias: ``"urdf"`` (the links' own masses, refused when links of the chain
            have none) or ``"none"`` (links massless: only the payload and the wrench load).
        payload: A payload on a frame, or None.
        wrench: An external wrench on a frame, or None.
        velocity: Joint velocities ``v`` (``nv``) [rad/s, m/s]; None: zero.
        acceleration: Joint accelerations ``a`` (``nv``); None: zero.
    """

    gravity: tuple[float, float, float] = STANDARD_GRAVITY
    link_inertias: LinkInertias = "urdf"
    payload: Payload | None = None
    wrench: ExternalWrench | None = None
    velocity: tuple[float, ...] | None = field(default=None)
    acceleration: tuple[float, ...] | None = field(default=None)

    def __post_init__(self) -> None:
        object.__setattr__(self, "gravity", _vector("gravity", self.gravity))
        if self.link_inertias not in LINK_INERTIAS:
            raise LoadSpecError(
                f"link_inertias={self.link_inertias!r} is not valid; valid: {list(LINK_INERTIAS)}"
            )
        if self.payload is not None and not isinstance(self.payload, Payload):
            raise LoadSpecError(f"payload={self.payload!r} must be a Payload")
        if self.wrench is not None and not isinstance(self.wrench, ExternalWrench):
            raise LoadSpecError(f"wrench={self.wrench!r} must be an ExternalWrench")
        for name in ("velocity", "acceleration"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, _vector(name, value, None))

    @property
    def has_gravity(self) -> bool:
        """Whether gravity is on."""
        return any(g != 0.0 for g in self.gravity)

    @property
    def moving(self) -> bool:
        """Whether velocities or accelerations are given (inverse dynamics, not statics)."""
        return any(np.any(np.asarray(x)) for x in (self.velocity, self.acceleration) if x is not None)

    def with_payload_mass(self, mass: float) -> LoadSpec:
        """The same loads with the payload's mass set to ``mass``."""
        from dataclasses import replace

        if self.payload is None:
            raise LoadSpecError("with_payload_mass needs a payload in the load spec")
        return replace(self, payload=replace(self.payload, mass=mass))

    def to_dict(self) -> dict:
        """A JSON-friendly summary."""
        out: dict = {"gravity": list(self.gravity), "link_inertias": self.link_inertias}
        if self.payload is not None:
            p = self.payload
            out["payload"] = {"mass": p.mass, "frame": p.frame, "com": list(p.com), "inertia": p.inertia}
        if self.wrench is not None:
            w = self.wrench
            out["wrench"] = {
                "frame": w.frame,
                "force": list(w.force),
                "moment": list(w.moment),
                "reference": w.reference,
            }
        for name in ("velocity", "acceleration"):
            if getattr(self, name) is not None:
                out[name] = list(getattr(self, name))
        return out


def parse_payload(text: str) -> Payload:
    """A payload from ``"MASS@FRAME"`` (e.g. ``"3@tool0"``, a point mass at the frame origin)."""
    mass, sep, frame = str(text).partition("@")
    if not sep or not frame:
        raise LoadSpecError(f"payload {text!r} must read MASS@FRAME, e.g. '3@tool0' (kg at a frame)")
    try:
        value = float(mass)
    except ValueError:
        raise LoadSpecError(f"payload {text!r}: mass {mass!r} is not a number [kg]") from None
    return Payload(mass=value, frame=frame)


_LOAD_KEYS = {"gravity", "link_inertias", "velocity", "velocity_deg", "acceleration", "acceleration_deg"}
_LOAD_KEYS |= {"payload", "wrench"}
_PAYLOAD_KEYS = {"mass", "frame", "com", "inertia"}
_WRENCH_KEYS = {"frame", "force", "moment", "reference"}


def _check_keys(table: Mapping, allowed: set[str], where: str) -> None:
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise LoadSpecError(f"unknown key {unknown[0]!r} in [{where}]; valid keys: {sorted(allowed)}")


def parse_load_toml(text: str, *, source: str = "<string>") -> LoadSpec:
    """The ``[load]`` table of a TOML document as a :class:`LoadSpec` (defaults if absent)::

        [load]
        gravity = [0, 0, -9.81]      # m/s^2 in the base frame; false: off
        link_inertias = "urdf"       # or "none" (massless links)
        velocity = [0, 0.5, 0]       # rad/s per DoF (or velocity_deg in deg/s)
        acceleration = [0, 0, 0]     # rad/s^2 (or acceleration_deg)
        [load.payload]
        mass = 3.0                   # kg
        frame = "tool0"
        com = [0, 0, 0.05]           # m, frame axes
        inertia = [0.01, 0.01, 0.01, 0, 0, 0]   # Ixx Iyy Izz Ixy Ixz Iyz about the com
        [load.wrench]
        frame = "tool0"
        force = [0, 0, -10]          # N
        moment = [0, 0, 0]           # N m
        reference = "local"          # or "world"

    Raises:
        LoadSpecError: malformed TOML, unknown keys, bad values (named).
    """
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise LoadSpecError(f"load file {source} is not valid TOML: {exc}") from None
    table = doc.get("load", {})
    if not isinstance(table, Mapping):
        raise LoadSpecError(f"[load] in {source} must be a table")
    _check_keys(table, _LOAD_KEYS, "load")
    kw: dict = {}
    try:
        if "gravity" in table:
            g = table["gravity"]
            if g is False:
                kw["gravity"] = (0.0, 0.0, 0.0)
            elif g is True:
                kw["gravity"] = STANDARD_GRAVITY
            else:
                kw["gravity"] = _vector("gravity", g)
        if "link_inertias" in table:
            kw["link_inertias"] = table["link_inertias"]
        for name in ("velocity", "acceleration"):
            if name in table and name + "_deg" in table:
                raise LoadSpecError(f"[load] gives both {name} and {name}_deg; give one")
            if name in table:
                kw[name] = _vector(name, table[name], None)
            elif name + "_deg" in table:
                kw[name] = tuple(math.radians(v) for v in _vector(name + "_deg", table[name + "_deg"], None))
        if "payload" in table:
            p = table["payload"]
            if not isinstance(p, Mapping):
                raise LoadSpecError("[load.payload] must be a table")
            _check_keys(p, _PAYLOAD_KEYS, "load.payload")
            if "mass" not in p or "frame" not in p:
                raise LoadSpecError("[load.payload] needs mass (kg) and frame (a frame name)")
            kw["payload"] = Payload(**dict(p))
        if "wrench" in table:
            w = table["wrench"]
            if not isinstance(w, Mapping):
                raise LoadSpecError("[load.wrench] must be a table")
            _check_keys(w, _WRENCH_KEYS, "load.wrench")
            if "frame" not in w:
                raise LoadSpecError("[load.wrench] needs frame (a frame name)")
            kw["wrench"] = ExternalWrench(**dict(w))
        return LoadSpec(**kw)
    except LoadSpecError as exc:
        raise LoadSpecError(f"{source}: {exc}") from None


def load_load_toml(path: str | Path) -> LoadSpec:
    """Read the ``[load]`` table of a TOML file (see :func:`parse_load_toml`)."""
    path = Path(path)
    return parse_load_toml(read_toml_text(path, "load", LoadSpecError), source=str(path))
