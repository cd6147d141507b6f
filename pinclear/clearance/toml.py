"""The clearance TOML format (angles in degrees with ``_deg`` keys)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import fields
from pathlib import Path

from ..errors import ClearanceSpecError
from .spec import _ANGLE_KEYS, XI_READINGS, ClearanceSpec, JointClearance

_ALLOWED_KEYS = {
    "beta_xy_deg",
    "beta_z_deg",
    "gamma_deg",
    "b_xy",
    "b_z",
    "cov",
    "xi",
    "active",
    "passive",
}


def _joint_from_table(table: Mapping, where: str, base: JointClearance | None) -> JointClearance:
    unknown = set(table) - _ALLOWED_KEYS
    if unknown:
        hint = ""
        bad = sorted(unknown)[0]
        if bad in _ANGLE_KEYS:
            hint = f" (angles are given in degrees as {bad}_deg)"
        raise ClearanceSpecError(
            f"unknown key {bad!r} in [{where}]{hint}; valid keys: {sorted(_ALLOWED_KEYS)}"
        )
    kw: dict = {}
    for key, value in table.items():
        if key in ("active", "passive"):
            if not isinstance(value, bool):
                raise ClearanceSpecError(f"[{where}] {key}={value!r} must be true or false")
            kw["active"] = value if key == "active" else not value
            continue
        if key == "xi":
            if value not in XI_READINGS:
                raise ClearanceSpecError(
                    f"[{where}] xi={value!r} is not a reading of Eq. 3; valid: {list(XI_READINGS)}"
                )
            kw["xi"] = value
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ClearanceSpecError(f"[{where}] {key}={value!r} must be a number")
        if key.endswith("_deg"):
            kw[key[:-4]] = math.radians(value)
        else:
            kw[key] = float(value)
    if base is not None:
        merged = {f.name: getattr(base, f.name) for f in fields(base)}
        if "active" in kw and "beta_z" not in kw:
            # the default axial clearance follows the joint's role
            merged["beta_z"] = None
        merged.update(kw)
        kw = merged
    try:
        return JointClearance(**kw)
    except ClearanceSpecError as exc:
        raise ClearanceSpecError(f"[{where}]: {exc}") from None


def parse_clearance_toml(text: str, *, source: str = "<string>") -> ClearanceSpec:
    """Parse a clearance TOML document into a :class:`ClearanceSpec`.

    Format (all keys optional; angles in degrees with a ``_deg`` suffix)::

        sigma_q = 0.0            # actuator error std [rad or m]
        [default]
        beta_xy_deg = 0.1
        beta_z_deg = 0.05
        gamma_deg = 180
        b_xy = 5e-5
        b_z = 5e-5
        cov = 0.3333
        xi = "independent"      # or "per_joint": one normal shared by a joint's 5
        [joints.joint2]          # overrides, merged onto [default]
        b_xy = 1e-4
        passive = true

    and, for the loaded contact model (CONVENTIONS 9), at the top level::

        contact = "loaded"              # or "random" (the default)
        load_threshold_force = 1e-6     # [N]
        load_threshold_moment = 1e-6    # [N m]

    A ``[load]`` table may sit in the same file: it is the load spec
    (:func:`pinclear.loads.parse_load_toml`), not read here.

    Raises:
        ClearanceSpecError: malformed TOML, unknown keys, bad values.
    """
    from .._toml import TOMLDecodeError, loads_toml

    try:
        doc = loads_toml(text)
    except TOMLDecodeError as exc:
        raise ClearanceSpecError(f"clearance file {source} is not valid TOML: {exc}") from None
    top_allowed = {
        "default",
        "joints",
        "sigma_q",
        "contact",
        "load_threshold_force",
        "load_threshold_moment",
        "load",
    }
    unknown = set(doc) - top_allowed
    if unknown:
        raise ClearanceSpecError(
            f"unknown top-level key {sorted(unknown)[0]!r} in {source}; valid: {sorted(top_allowed)}"
        )
    default_tab = doc.get("default", {})
    if not isinstance(default_tab, Mapping):
        raise ClearanceSpecError(f"[default] in {source} must be a table")
    default = _joint_from_table(default_tab, "default", None)
    joints_tab = doc.get("joints", {})
    if not isinstance(joints_tab, Mapping):
        raise ClearanceSpecError(f"[joints] in {source} must be a table of joint tables")
    joints = {}
    for name, tab in joints_tab.items():
        if not isinstance(tab, Mapping):
            raise ClearanceSpecError(f"[joints.{name}] in {source} must be a table")
        joints[name] = _joint_from_table(tab, f"joints.{name}", default)
    sigma_q = doc.get("sigma_q", 0.0)
    if isinstance(sigma_q, bool) or not isinstance(sigma_q, (int, float)):
        raise ClearanceSpecError(f"sigma_q={sigma_q!r} in {source} must be a number")
    thr = []
    for key in ("load_threshold_force", "load_threshold_moment"):
        value = doc.get(key, 1e-6)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ClearanceSpecError(f"{key}={value!r} in {source} must be a number")
        thr.append(float(value))
    try:
        return ClearanceSpec(
            default=default,
            joints=joints,
            sigma_q=float(sigma_q),
            contact=doc.get("contact", "random"),
            load_threshold=(thr[0], thr[1]),
        )
    except ClearanceSpecError as exc:
        raise ClearanceSpecError(f"{source}: {exc}") from None


def load_clearance_toml(path: str | Path) -> ClearanceSpec:
    """Read a clearance TOML file (see :func:`parse_clearance_toml`)."""
    from .._toml import read_toml_text

    path = Path(path)
    return parse_clearance_toml(read_toml_text(path, "clearance", ClearanceSpecError), source=str(path))
