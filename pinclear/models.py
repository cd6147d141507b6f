"""Modified (Craig) Denavit-Hartenberg tables turned into URDF with yourdfpy.

CONVENTIONS section 1: the joint frame of row ``j`` is placed at
``RotX(alpha_{j-1}) . TransX(a_{j-1}) . TransZ(d_j)`` from the previous joint frame, the
joint turns (or slides) about its ``+z`` axis, and a final fixed row gives the
end-effector frame. Link lengths are plain parameters, so design studies can sweep them.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yourdfpy

from .errors import InvalidParameterError

__all__ = [
    "DHRow",
    "PAPER_3R_LIMITS_DEG",
    "PAPER_SERIAL_MODELS",
    "dh_chain_joints",
    "dh_transform",
    "dh_urdf",
    "paper_3r_rows",
    "paper_3r_urdf",
    "write_urdf",
]

_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed")

#: Joint limits of the paper's 3R arm (section 4.1), in degrees.
PAPER_3R_LIMITS_DEG: tuple[tuple[float, float], ...] = ((-100.0, 90.0), (-90.0, 45.0), (-90.0, 90.0))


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
                name=jname, type=row.joint, parent=current, child=child, origin=origin,
                axis=axis, limit=limit,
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
    links, joints = dh_chain_joints(rows, parent=base, ee_link=ee_link)
    robot = yourdfpy.Robot(name=name, links=[yourdfpy.Link(name=base), *links], joints=joints)
    urdf = yourdfpy.URDF(robot=robot, build_scene_graph=False, load_meshes=False)
    # yourdfpy builds the XML tree; lxml pretty-prints it (write_xml_string drops kwargs).
    from lxml import etree

    tree = urdf.write_xml()
    return etree.tostring(tree, pretty_print=True, xml_declaration=True, encoding="utf-8").decode()


def paper_3r_rows(
    a2: float = 0.15,
    d3: float = 0.01,
    d4: float = 0.10,
    limits_deg: Sequence[tuple[float, float]] = PAPER_3R_LIMITS_DEG,
) -> list[DHRow]:
    """Table 1 of the paper: the 3R arm, lengths in [m], limits in [deg]."""
    for key, value in (("a2", a2), ("d3", d3), ("d4", d4)):
        if not (math.isfinite(value) and value >= 0.0):
            raise InvalidParameterError(f"3R link length {key}={value!r} must be finite and >= 0 [m]")
    if len(limits_deg) != 3:
        raise InvalidParameterError(f"the 3R needs 3 joint limit pairs; got {len(limits_deg)}")
    lim = [(math.radians(lo), math.radians(hi)) for lo, hi in limits_deg]
    h = -math.pi / 2
    return [
        DHRow(0.0, 0.0, 0.0, joint="revolute", lower=lim[0][0], upper=lim[0][1], name="joint1"),
        DHRow(h, 0.0, 0.0, joint="revolute", lower=lim[1][0], upper=lim[1][1], name="joint2"),
        DHRow(0.0, a2, d3, joint="revolute", lower=lim[2][0], upper=lim[2][1], name="joint3"),
        DHRow(h, 0.0, d4, joint="fixed", name="ee_joint"),
    ]


def paper_3r_urdf(a2: float = 0.15, d3: float = 0.01, d4: float = 0.10) -> str:
    """URDF text of the paper's 3R arm (Table 1) with end-effector frame ``ee``."""
    return dh_urdf(paper_3r_rows(a2, d3, d4), name="paper_3r")


def write_urdf(text: str, path: str | Path) -> Path:
    """Write URDF text atomically (a temporary file renamed into place)."""
    from ._io import write_text_atomic

    return write_text_atomic(path, text)


#: Generated serial models reachable by short name in :func:`pinclear.load_robot`.
PAPER_SERIAL_MODELS: dict[str, Callable[[], str]] = {"paper_3r": paper_3r_urdf}
