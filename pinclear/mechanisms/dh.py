"""Modified (Craig) Denavit-Hartenberg tables turned into URDF.

CONVENTIONS section 1: the joint frame of row ``j`` is placed at
``RotX(alpha_{j-1}) . TransX(a_{j-1}) . TransZ(d_j)`` from the previous joint frame, the
joint turns (or slides) about its ``+z`` axis, and a final fixed row gives the
end-effector frame. Link lengths are plain parameters, so design studies can sweep them.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InvalidParameterError

if TYPE_CHECKING:
    import yourdfpy

__all__ = [
    "DHRow",
    "dh_chain_joints",
    "dh_transform",
    "dh_urdf",
    "write_urdf",
]

_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed")


@dataclass(frozen=True)
class DHRow:
    """One row of a modified D-H table.

    Attributes:
        alpha: Twist ``alpha_{j-1}`` in [rad].
        a: Length ``a_{j-1}`` in [m].
        d: Offset ``d_j`` in [m].
        theta: Constant joint-angle offset ``theta_j`` in [rad] (fixed rows only).
        joint: ``"revolute"``, ``"continuous"``, ``"prismatic"`` or ``"fixed"``.
        lower: Lower joint limit in [rad] or [m] (revolute/prismatic).
        upper: Upper joint limit in [rad] or [m].
        name: Joint name; the child link is named ``link_<name>`` unless it is the last.
    """

    alpha: float
    a: float
    d: float
    theta: float = 0.0
    joint: str = "revolute"
    lower: float = -math.pi
    upper: float = math.pi
    name: str = ""

    def __post_init__(self) -> None:
        if self.joint not in _JOINT_TYPES:
            raise InvalidParameterError(
                f'D-H joint type "{self.joint}" is not valid; valid types: {list(_JOINT_TYPES)}'
            )
        for key in ("alpha", "a", "d", "theta", "lower", "upper"):
            value = getattr(self, key)
            if not math.isfinite(value):
                raise InvalidParameterError(f"D-H {key}={value!r} must be a finite number")
        if self.joint in ("revolute", "prismatic") and not self.lower < self.upper:
            raise InvalidParameterError(
                f"D-H joint {self.name!r}: lower limit {self.lower} must be below upper {self.upper}"
            )


def dh_transform(alpha: float, a: float, d: float, theta: float = 0.0) -> np.ndarray:
    """Homogeneous transform ``RotX(alpha) TransX(a) TransZ(d) RotZ(theta)`` (4 x 4)."""
    ca, sa = math.cos(alpha), math.sin(alpha)
    ct, st = math.cos(theta), math.sin(theta)
    rx = np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]])
    rz = np.array([[ct, -st, 0], [st, ct, 0], [0, 0, 1]])
    out = np.eye(4)
    out[:3, :3] = rx @ rz
    out[:3, 3] = rx @ np.array([a, 0.0, d])
    return out


def dh_chain_joints(
    rows: Sequence[DHRow],
    *,
    parent: str,
    prefix: str = "",
    ee_link: str = "ee",
    base_origin: np.ndarray | None = None,
) -> tuple[list[yourdfpy.Link], list[yourdfpy.Joint]]:
    """Links and joints of one D-H chain hanging from link ``parent``.

    Args:
        rows: The D-H rows, base to tip; the last row's child link is ``ee_link``.
        parent: Name of the existing link the chain starts from.
        prefix: Prepended to generated joint and link names (for several chains).
        ee_link: Name of the last child link.
        base_origin: Optional 4 x 4 transform applied before the first row (chain
            orientation ``R_i`` of the paper's parallel mechanisms).

    Returns:
        ``(links, joints)``, ready to add to a :class:`yourdfpy.Robot`.
    """
    import yourdfpy  # heavy (trimesh): imported only when a URDF is generated

    links: list[yourdfpy.Link] = []
    joints: list[yourdfpy.Joint] = []
    current = parent
    for k, row in enumerate(rows, start=1):
        jname = prefix + (row.name or f"joint{k}")
        child = ee_link if k == len(rows) else f"{prefix}link{k}"
        origin = dh_transform(row.alpha, row.a, row.d, row.theta)
        if k == 1 and base_origin is not None:
            origin = np.asarray(base_origin, dtype=float) @ origin
        limit = None
        if row.joint in ("revolute", "prismatic"):
            limit = yourdfpy.Limit(effort=100.0, velocity=1.0, lower=row.lower, upper=row.upper)
        axis = None if row.joint == "fixed" else np.array([0.0, 0.0, 1.0])
        joints.append(
            yourdfpy.Joint(
                name=jname,
                type=row.joint,
                parent=current,
                child=child,
                origin=origin,
                axis=axis,
                limit=limit,
            )
        )
        links.append(yourdfpy.Link(name=child))
        current = child
    return links, joints


def dh_urdf(rows: Sequence[DHRow], *, name: str, base: str = "base", ee_link: str = "ee") -> str:
    """URDF text of a serial arm given by a modified D-H table.

    The last row should be the fixed end-effector row; its child link (and so the
    Pinocchio frame) is named ``ee_link``.
    """
    if len(rows) < 2:
        raise InvalidParameterError(
            f"a D-H table needs at least one joint row and the end-effector row; got {len(rows)}"
        )
    root = ET.Element("robot", name=name)
    ET.SubElement(root, "link", name=base)
    names = [ee_link if k == len(rows) else f"link{k}" for k in range(1, len(rows) + 1)]
    for child in names:
        ET.SubElement(root, "link", name=child)
    for k, (row, child) in enumerate(zip(rows, names, strict=True), start=1):
        _joint_element(root, row, row.name or f"joint{k}", base if k == 1 else names[k - 2], child)
    ET.indent(root)
    text = ET.tostring(root, encoding="unicode").replace(" />", "/>")  # as lxml writes it
    return "<?xml version='1.0' encoding='utf-8'?>\n" + text + "\n"


def _joint_element(root, row: DHRow, name: str, parent: str, child: str) -> None:
    """The ``<joint>`` element of one D-H row (the standard library writes the XML:
    yourdfpy pulls in trimesh, ~0.7 s of import, which the CLI should not pay)."""
    import pinocchio as pin

    t = dh_transform(row.alpha, row.a, row.d, row.theta)
    joint = ET.SubElement(root, "joint", name=name, type=row.joint)
    ET.SubElement(joint, "parent", link=parent)
    ET.SubElement(joint, "child", link=child)
    rpy = pin.rpy.matrixToRpy(t[:3, :3])
    ET.SubElement(joint, "origin", xyz=_floats(t[:3, 3]), rpy=_floats(rpy))
    if row.joint != "fixed":
        ET.SubElement(joint, "axis", xyz="0.0 0.0 1.0")
    if row.joint in ("revolute", "prismatic"):
        ET.SubElement(
            joint,
            "limit",
            effort="100.0",
            velocity="1.0",
            lower=str(float(row.lower)),
            upper=str(float(row.upper)),
        )


def _floats(values) -> str:
    return " ".join(str(float(v)) for v in values)


def write_urdf(text: str, path: str | Path) -> Path:
    """Write URDF text atomically (a temporary file renamed into place)."""
    from .._io import write_text_atomic

    return write_text_atomic(path, text)
