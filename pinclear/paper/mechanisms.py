"""The paper's parallel mechanisms (section 4.2-4.3) as URDF trees plus sidecars.

**5R planar five-bar** (Table 3, Fig. 9). Reading of the paper: ``O`` is the midpoint of
``A1 A2`` and ``L3 = |O A_i|`` is *half* the base length, as Table 3 says
(``a_0 = -L3`` for chain 2) and as in Liu et al.'s 5R atlases, where
``L1 + L2 + L3 = 0.3`` with ``L3 <= 0.15``. Chain 1 starts at ``A1 = (+L3, 0)``,
chain 2 at ``A2 = (-L3, 0)``; each has an active joint at ``A_i``, a link ``L1``, a
passive joint at ``B_i`` and a link ``L2`` to ``P``. Table 3's row ``P`` (angle
``theta_2``) is the pin joining the two distal links: it is the last joint of chain 2
(``chain2_pin_P``), whose child frame ``chain2_P`` is the end effector ("``P`` joined
to the second chain"). Chain 1 ends in the frame ``chain1_P`` on its distal link; the
loop is closed by a *frame* closure ``chain1_P == chain2_P`` (the pin's child body is
chain 1's distal link), which also fixes the pin angle. The reference configuration
is the "+-" working mode (both elbows outward) with ``P`` above ``B1 B2``. The other
reading of "this length is defined as L3" (``L3 = |A1 A2|``, so ``|O A_i| = L3/2``) is
``oa="L3/2"`` (:data:`pinclear.paper.readings.FIVE_R_BASE_READINGS`).

**Cartesian parallel manipulator** (Table 4, Fig. 13). Each chain ``j`` is a
prismatic actuator followed by three revolute joints (Table 4: links ``l1``, ``l2``
and the platform offset ``lp``) whose axes are *parallel to the slider*, as in Kim and
Tsai's CPM; this is the only reading in which the platform translates with
``q = (x, y, z)`` and ``J = I`` as the paper states. The chain acting along ``X`` has
orientation ``R(90 deg, Y)`` (its revolute axes along ``X``), the one along ``Y`` has
``R(90 deg, X)`` and the one along ``Z`` has ``I``: the paper's ``R1, R2, R3`` assigned
to the chains whose revolute axes they align (the paper lists them in the opposite
order to the actuators). The sliders run on the base axes through the origin, so the
platform point is ``P = q`` exactly. Chain 3 (along ``Z``) carries the platform
(``platform``, the end effector); chains 1 and 2 end in ``chain1_P`` / ``chain2_P``
and close on the platform frames ``platform_1`` / ``platform_2`` (frame closures).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin
import yourdfpy

from .._io import write_text_atomic
from ..errors import ClosedChainError, InvalidParameterError
from ..mechanisms.closed.chain import ClosedChain, Closure, parse_sidecar, sidecar_path, sidecar_text
from ..mechanisms.dh import DHRow, dh_chain_joints

__all__ = [
    "PAPER_MECHANISMS",
    "cpm_home",
    "paper_5r",
    "paper_5r_half_base",
    "paper_5r_ik",
    "paper_5r_sidecar",
    "paper_5r_urdf",
    "paper_cpm",
    "paper_cpm_sidecar",
    "paper_cpm_urdf",
    "write_paper_files",
]

#: Paper values [m].
PAPER_5R_LENGTHS = {"L1": 0.12, "L2": 0.10, "L3": 0.08}
PAPER_CPM_LENGTHS = {"l1": 0.075, "l2": 0.075, "lp": 0.018}
#: Reference end-effector point of the 5R, as a fraction of L1 + L2 above O.
_5R_REF_HEIGHT = 0.65
_TWO_PI = 2.0 * math.pi


def _check_lengths(**lengths: float) -> None:
    for key, value in lengths.items():
        if (
            isinstance(value, bool)
            or not isinstance(value, (int, float, np.floating))
            or not math.isfinite(value)
            or value <= 0.0
        ):
            raise InvalidParameterError(f"link length {key}={value!r} must be a finite number > 0 [m]")


def _xml(robot: yourdfpy.Robot) -> str:
    from lxml import etree

    urdf = yourdfpy.URDF(robot=robot, build_scene_graph=False, load_meshes=False)
    return etree.tostring(
        urdf.write_xml(), pretty_print=True, xml_declaration=True, encoding="utf-8"
    ).decode()


def _rev(a: float, name: str, joint: str = "revolute") -> DHRow:
    return DHRow(0.0, a, 0.0, joint=joint, lower=-_TWO_PI, upper=_TWO_PI, name=name)


# -- 5R ------------------------------------------------------------------------------
#: Readings of the 5R base length: ``|O A_i|`` as a multiple of ``L3``.
_5R_OA = {"L3": 1.0, "L3/2": 0.5}


def paper_5r_half_base(L3: float, oa: str = "L3") -> float:
    """``|O A_i|`` [m] of the 5R under base reading ``oa`` (``"L3"`` or ``"L3/2"``)."""
    if oa not in _5R_OA:
        raise InvalidParameterError(
            f'5R base reading oa={oa!r} is not valid; valid: {sorted(_5R_OA)} ("L3": |O A_i| = L3, '
            'Table 3\'s a_0 = -L3; "L3/2": |A1 A2| = L3)'
        )
    return _5R_OA[oa] * L3


def paper_5r_urdf(L1: float = 0.12, L2: float = 0.10, L3: float = 0.08, *, oa: str = "L3") -> str:
    """URDF text of the 5R five-bar tree (Table 3 for each chain), lengths in [m].

    ``oa``: base reading, ``|O A_i| = L3`` (default) or ``L3/2``.
    """
    _check_lengths(L1=L1, L2=L2, L3=L3)
    h = paper_5r_half_base(L3, oa)
    links = [yourdfpy.Link(name="base")]
    joints = []
    rows1 = [_rev(h, "active"), _rev(L1, "passive"), _rev(L2, "P_joint", "fixed")]
    rows2 = [_rev(-h, "active"), _rev(L1, "passive"), _rev(L2, "pin_P")]
    for prefix, rows in (("chain1_", rows1), ("chain2_", rows2)):
        lk, jt = dh_chain_joints(rows, parent="base", prefix=prefix, ee_link=prefix + "P")
        links += lk
        joints += jt
    return _xml(yourdfpy.Robot(name="paper_5r", links=links, joints=joints))


def paper_5r_ik(
    point: Sequence[float],
    L1: float,
    L2: float,
    L3: float,
    mode: tuple[int, int] = (-1, 1),
    *,
    oa: str = "L3",
) -> np.ndarray | None:
    """Closed-form inverse kinematics of the 5R: configuration ``(nq,)`` or None.

    Independent of the numerical machinery (used for reference configurations and as
    a check). Joint order: chain1 active, passive; chain2 active, passive, pin.

    Args:
        point: ``(x, y)`` of ``P`` in [m].
        mode: Elbow sign per chain (``-1`` clockwise from ``A_i P``); ``(-1, 1)`` puts
            both elbows outward (the "+-" working mode).
        oa: Base reading, ``|O A_i| = L3`` (default) or ``L3/2``.
    """
    x, y = float(point[0]), float(point[1])
    h = paper_5r_half_base(L3, oa)
    out = []
    dirs = []
    for base_x, s in ((h, mode[0]), (-h, mode[1])):
        dx, dy = x - base_x, y
        d = math.hypot(dx, dy)
        if d > L1 + L2 or d < abs(L1 - L2) or d == 0.0:
            return None
        cos_a = (L1 * L1 + d * d - L2 * L2) / (2.0 * L1 * d)
        alpha = math.acos(max(-1.0, min(1.0, cos_a)))
        ta = math.atan2(dy, dx) + s * alpha
        bx, by = base_x + L1 * math.cos(ta), L1 * math.sin(ta)
        td = math.atan2(y - by, x - bx)
        out += [ta, _wrap(td - ta)]
        dirs.append(td)
    pin_angle = _wrap(dirs[0] - dirs[1])
    return np.array(out + [pin_angle])


def _wrap(a: float) -> float:
    return (a + math.pi) % _TWO_PI - math.pi


def paper_5r_sidecar(L1: float = 0.12, L2: float = 0.10, L3: float = 0.08, *, oa: str = "L3") -> str:
    """Sidecar TOML text of the 5R (closure, actuators, end effector, reference)."""
    model = pin.buildModelFromXML(paper_5r_urdf(L1, L2, L3, oa=oa))
    return sidecar_text(_5r_kwargs(model, L1, L2, L3, oa), model=model)


def _5r_kwargs(model: pin.Model, L1: float, L2: float, L3: float, oa: str = "L3") -> dict:
    h = _5R_REF_HEIGHT * (L1 + L2)
    q = None
    for frac in (1.0, 0.8, 0.6, 0.4):  # a reachable point on the symmetry axis
        q = paper_5r_ik((0.0, frac * h), L1, L2, L3, oa=oa)
        if q is not None:
            break
    if q is None:
        raise ClosedChainError(
            f"5R with L1={L1}, L2={L2}, L3={L3} cannot reach any point of its symmetry axis "
            "above the base; choose lengths with L1 + L2 > L3"
        )
    qref = pin.neutral(model)
    names = ["chain1_active", "chain1_passive", "chain2_active", "chain2_passive", "chain2_pin_P"]
    for name, v in zip(names, q, strict=True):
        qref[model.joints[model.getJointId(name)].idx_q] = v
    return dict(
        name="paper_5r",
        closures=(Closure("chain1_P", "chain2_P", "frame", "loop_P"),),
        active=("chain1_active", "chain2_active"),
        ee_frame="chain2_P",
        task=(0, 1),
        chain_ends=("chain1_P", "chain2_P"),
        q_reference=qref,
        parameters={
            "L1": L1,
            "L2": L2,
            "L3": L3,
            **({} if oa == "L3" else {"OA": paper_5r_half_base(L3, oa)}),
        },
    )


def paper_5r(L1: float = 0.12, L2: float = 0.10, L3: float = 0.08, *, oa: str = "L3") -> ClosedChain:
    """The paper's 5R five-bar as a :class:`ClosedChain` (lengths in [m]).

    ``oa``: base reading, ``|O A_i| = L3`` (default, Table 3) or ``"L3/2"``
    (``L3 = |A1 A2|``); ``parameters["OA"]`` records ``|O A_i|`` under the latter.
    """
    xml = paper_5r_urdf(L1, L2, L3, oa=oa)
    model = pin.buildModelFromXML(xml)
    return ClosedChain(model=model, urdf_xml=xml, **_5r_kwargs(model, L1, L2, L3, oa))


# -- CPM ------------------------------------------------------------------------------
#: Slider axis (base frame) and chain orientation per chain.
_CPM_CHAINS = (
    (np.array([1.0, 0.0, 0.0]), pin.utils.rotate("y", math.pi / 2)),
    (np.array([0.0, 1.0, 0.0]), pin.utils.rotate("x", math.pi / 2)),
    (np.array([0.0, 0.0, 1.0]), np.eye(3)),
)


def paper_cpm_urdf(l1: float = 0.075, l2: float = 0.075, lp: float = 0.018, travel: float = 0.5) -> str:
    """URDF text of the CPM tree (Table 4 per chain, sliders along X, Y, Z)."""
    _check_lengths(l1=l1, l2=l2, lp=lp, travel=travel)
    links = [yourdfpy.Link(name="base")]
    joints = []
    for k, (axis, rot) in enumerate(_CPM_CHAINS, start=1):
        prefix = f"chain{k}_"
        carriage = prefix + "carriage"
        links.append(yourdfpy.Link(name=carriage))
        joints.append(
            yourdfpy.Joint(
                name=prefix + "slider",
                type="prismatic",
                parent="base",
                child=carriage,
                origin=np.eye(4),
                axis=axis,
                limit=yourdfpy.Limit(effort=100.0, velocity=1.0, lower=-travel, upper=travel),
            )
        )
        base = np.eye(4)
        base[:3, :3] = rot
        rows = [_rev(0.0, "r1"), _rev(l1, "r2"), _rev(l2, "r3"), _rev(lp, "P_joint", "fixed")]
        lk, jt = dh_chain_joints(rows, parent=carriage, prefix=prefix, ee_link=prefix + "P", base_origin=base)
        links += lk
        joints += jt
    for name, rot in (
        ("platform", np.eye(3)),
        ("platform_1", _CPM_CHAINS[0][1]),
        ("platform_2", _CPM_CHAINS[1][1]),
    ):
        origin = np.eye(4)
        origin[:3, :3] = rot
        links.append(yourdfpy.Link(name=name))
        joints.append(
            yourdfpy.Joint(name=name + "_joint", type="fixed", parent="chain3_P", child=name, origin=origin)
        )
    return _xml(yourdfpy.Robot(name="paper_cpm", links=links, joints=joints))


def cpm_home(l1: float, l2: float) -> np.ndarray:
    """Home point ``h (1, 1, 1)``, ``h = (l1 + l2) / 2``: corner of the GRI cuboid [m]."""
    return np.full(3, 0.5 * (l1 + l2))


def _rrr_ik(u: float, v: float, l1: float, l2: float, lp: float, elbow: int = 1):
    """Angles of a planar R-R-R reaching ``(u, v)`` with the last link ``lp`` along +x."""
    wx, wy = u - lp, v
    d = math.hypot(wx, wy)
    if d > l1 + l2 or d < abs(l1 - l2) or d == 0.0:
        return None
    c2 = (d * d - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    t2 = elbow * math.acos(max(-1.0, min(1.0, c2)))
    t1 = math.atan2(wy, wx) - math.atan2(l2 * math.sin(t2), l1 + l2 * math.cos(t2))
    return t1, t2, -t1 - t2


def _cpm_kwargs(
    model: pin.Model, l1: float, l2: float, lp: float, point: Sequence[float] | None = None
) -> dict:
    p = cpm_home(l1, l2) + 0.25 * min(l1, l2) / 2.0 if point is None else np.asarray(point, float)
    qref = pin.neutral(model)
    for k, (axis, rot) in enumerate(_CPM_CHAINS, start=1):
        local = rot.T @ p  # platform point in the chain frame (slider along local z)
        sol = _rrr_ik(local[0], local[1], l1, l2, lp)
        if sol is None:
            raise ClosedChainError(
                f"CPM chain {k} with l1={l1}, l2={l2}, lp={lp} cannot reach its reference point "
                f"{p.tolist()}; choose lengths with "
                f"l1 + l2 > {float(np.hypot(local[0] - lp, local[1])):.4g} m"
            )
        qref[model.joints[model.getJointId(f"chain{k}_slider")].idx_q] = float(axis @ p)
        for name, v in zip(("r1", "r2", "r3"), sol, strict=True):
            qref[model.joints[model.getJointId(f"chain{k}_{name}")].idx_q] = v
    return dict(
        name="paper_cpm",
        closures=(
            Closure("chain1_P", "platform_1", "frame", "loop_1"),
            Closure("chain2_P", "platform_2", "frame", "loop_2"),
        ),
        active=("chain1_slider", "chain2_slider", "chain3_slider"),
        ee_frame="platform",
        task=(0, 1, 2),
        chain_ends=("chain1_P", "chain2_P", "platform"),
        q_reference=qref,
        parameters={"l1": l1, "l2": l2, "lp": lp},
    )


def paper_cpm_sidecar(l1: float = 0.075, l2: float = 0.075, lp: float = 0.018) -> str:
    """Sidecar TOML text of the CPM."""
    model = pin.buildModelFromXML(paper_cpm_urdf(l1, l2, lp))
    return sidecar_text(_cpm_kwargs(model, l1, l2, lp), model=model)


def paper_cpm(l1: float = 0.075, l2: float = 0.075, lp: float = 0.018) -> ClosedChain:
    """The paper's Cartesian parallel manipulator as a :class:`ClosedChain` [m]."""
    xml = paper_cpm_urdf(l1, l2, lp)
    model = pin.buildModelFromXML(xml)
    return ClosedChain(model=model, urdf_xml=xml, **_cpm_kwargs(model, l1, l2, lp))


#: Short names accepted by :func:`pinclear.mechanisms.closed.load_mechanism`.
PAPER_MECHANISMS: dict[str, Callable[[], ClosedChain]] = {
    "paper_5r": paper_5r,
    "paper_cpm": paper_cpm,
}


def write_paper_files(directory: str | Path) -> list[Path]:
    """Write ``paper_5r.urdf``, ``paper_cpm.urdf`` and their sidecars (atomically).

    The files are generated from the paper's lengths; ``tests/test_closed_chains.py``
    regenerates them and compares.
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    out = []
    for stem, urdf, side in (
        ("paper_5r", paper_5r_urdf(), paper_5r_sidecar()),
        ("paper_cpm", paper_cpm_urdf(), paper_cpm_sidecar()),
    ):
        for path, text in (
            (directory / f"{stem}.urdf", urdf),
            (sidecar_path(directory / f"{stem}.urdf"), side),
        ):
            write_text_atomic(path, text)
            out.append(path)
    # make sure what was written loads back
    for stem in ("paper_5r", "paper_cpm"):
        model = pin.buildModelFromUrdf(str(directory / f"{stem}.urdf"))
        parse_sidecar(sidecar_path(directory / f"{stem}.urdf").read_text(), model)
    return out


if __name__ == "__main__":  # pragma: no cover
    import sys

    for p in write_paper_files(sys.argv[1] if len(sys.argv) > 1 else "urdf"):
        print(p)
