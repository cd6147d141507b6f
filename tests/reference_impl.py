"""Independent reference implementation of CONVENTIONS sections 1-5 (serial arms).

Written from CONVENTIONS.md and the paper only, without reading pinclear's
propagation / clearance / limit-state / reliability code, in plain numpy + scipy:

* URDF parsing with ``xml.etree`` (origins xyz/rpy, axes, joint types, fixed and
  locked joints);
* forward kinematics with 4x4 homogeneous matrices;
* clearance frames (CONVENTIONS 1), error screws (2), random model (3), the
  paper's defaults (4), the linear map ``M`` with a hand-written adjoint and the
  exact error with ``scipy.linalg.expm`` of the 4x4 twist matrix (5);
* a plain Monte Carlo ``p_f`` with its own random stream;
* the paper's 3R from its modified (Craig) D-H table (Table 1), with a closed-form
  end-effector position and positioning Jacobian.

Ordering everywhere is the paper's: screws ``[dr; dt]`` and errors ``[dp_r; dp_t]``.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.linalg
from scipy.spatial.transform import Rotation

# --------------------------------------------------------------------------------------
# Paper defaults (CONVENTIONS section 4), in SI units.
# --------------------------------------------------------------------------------------
BETA_XY = math.radians(0.1)
BETA_Z_ACTIVE = math.radians(0.05)
GAMMA = math.radians(180.0)
B_XY = 5e-5
B_Z = 5e-5
COV = 1.0 / 3.0
E_MAX = 1e-3

# Paper 3R (section 4.1).
A2, D3, D4 = 0.15, 0.01, 0.10


# --------------------------------------------------------------------------------------
# Small SO(3)/SE(3) helpers.
# --------------------------------------------------------------------------------------
def skew(v: np.ndarray) -> np.ndarray:
    """3x3 cross-product matrix of ``v``."""
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def rot_axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues' rotation matrix about unit ``axis`` by ``angle`` [rad]."""
    a = np.asarray(axis, float)
    a = a / np.linalg.norm(a)
    k = skew(a)
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


def rpy_matrix(rpy) -> np.ndarray:
    """URDF roll-pitch-yaw: ``Rz(yaw) Ry(pitch) Rx(roll)``."""
    r, p, y = rpy
    rx = rot_axis_angle(np.array([1.0, 0, 0]), r)
    ry = rot_axis_angle(np.array([0, 1.0, 0]), p)
    rz = rot_axis_angle(np.array([0, 0, 1.0]), y)
    return rz @ ry @ rx


def homogeneous(R: np.ndarray | None = None, p=None) -> np.ndarray:
    """4x4 matrix from a rotation and a translation."""
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if p is not None:
        T[:3, 3] = p
    return T


def inv_h(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid 4x4 transform."""
    R, p = T[:3, :3], T[:3, 3]
    return homogeneous(R.T, -R.T @ p)


def adjoint(T: np.ndarray) -> np.ndarray:
    """6x6 adjoint of ``T`` for twists ordered ``[w; v]`` (paper Eq. 7)."""
    R, p = T[:3, :3], T[:3, 3]
    ad = np.zeros((6, 6))
    ad[:3, :3] = R
    ad[3:, :3] = skew(p) @ R
    ad[3:, 3:] = R
    return ad


def twist_exp(screw: np.ndarray) -> np.ndarray:
    """SE(3) exponential of a twist ``[w; v]``: ``expm([[w^, v], [0, 0]])``."""
    if not np.any(screw):
        return np.eye(4)  # exact, and skips expm for the unperturbed joints
    X = np.zeros((4, 4))
    X[:3, :3] = skew(screw[:3])
    X[:3, 3] = screw[3:]
    return scipy.linalg.expm(X)


def min_rotation_z_to(a: np.ndarray) -> np.ndarray:
    """Minimal rotation taking ``+z`` onto unit ``a`` (pi about ``x`` for ``-z``)."""
    a = np.asarray(a, float) / np.linalg.norm(a)
    z = np.array([0.0, 0.0, 1.0])
    c = float(z @ a)
    if c > 1.0 - 1e-12:
        return np.eye(3)
    if c < -1.0 + 1e-12:
        return rot_axis_angle(np.array([1.0, 0.0, 0.0]), math.pi)
    k = np.cross(z, a)
    return rot_axis_angle(k / np.linalg.norm(k), math.acos(max(-1.0, min(1.0, c))))


def rot_log(R: np.ndarray) -> np.ndarray:
    """Rotation vector of ``R`` (matrix logarithm on SO(3))."""
    return Rotation.from_matrix(R).as_rotvec()


# --------------------------------------------------------------------------------------
# URDF parsing and the serial chain.
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RefJoint:
    """One URDF joint on the chain.

    Attributes:
        name: Joint name.
        kind: ``"revolute"``, ``"prismatic"`` or ``"fixed"`` (continuous -> revolute,
            locked joints -> fixed).
        origin: 4x4 parent-link -> joint frame before motion.
        axis: Unit axis in the joint frame.
        lower, upper: Limits [rad or m] (``-inf``/``inf`` when absent).
    """

    name: str
    kind: str
    origin: np.ndarray
    axis: np.ndarray
    lower: float = -math.inf
    upper: float = math.inf


@dataclass(frozen=True)
class RefChain:
    """A serial chain from the URDF root link to ``tip``.

    Attributes:
        joints: Joints from base to tip (fixed ones included).
        tip: Tip link name.
    """

    joints: tuple[RefJoint, ...]
    tip: str

    @property
    def movable_names(self) -> tuple[str, ...]:
        """Names of the joints with a configuration variable, base to tip."""
        return tuple(j.name for j in self.joints if j.kind != "fixed")

    @property
    def clearance_names(self) -> tuple[str, ...]:
        """Joints carrying a clearance screw (revolute only, CONVENTIONS 1)."""
        return tuple(j.name for j in self.joints if j.kind == "revolute")

    def limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper limits of the movable joints."""
        mv = [j for j in self.joints if j.kind != "fixed"]
        return np.array([j.lower for j in mv]), np.array([j.upper for j in mv])


def parse_urdf_chain(xml_text: str, tip: str, locked: tuple[str, ...] = ()) -> RefChain:
    """Parse URDF text and return the chain from the root link to link ``tip``.

    Args:
        xml_text: URDF document.
        tip: Name of the end-effector link.
        locked: Joint names treated as fixed at 0.
    """
    root = ET.fromstring(xml_text)
    by_child = {}
    for j in root.findall("joint"):
        by_child[j.find("child").get("link")] = j
    chain = []
    link = tip
    while link in by_child:
        j = by_child[link]
        chain.append(j)
        link = j.find("parent").get("link")
    chain.reverse()
    joints = []
    for j in chain:
        o = j.find("origin")
        xyz = [0.0, 0.0, 0.0]
        rpy = [0.0, 0.0, 0.0]
        if o is not None:
            if o.get("xyz"):
                xyz = [float(v) for v in o.get("xyz").split()]
            if o.get("rpy"):
                rpy = [float(v) for v in o.get("rpy").split()]
        a = j.find("axis")
        axis = np.array([1.0, 0.0, 0.0])  # URDF default axis
        if a is not None and a.get("xyz"):
            axis = np.array([float(v) for v in a.get("xyz").split()])
        axis = axis / np.linalg.norm(axis)
        kind = j.get("type")
        if kind == "continuous":
            kind = "revolute"
        if j.get("name") in locked:
            kind = "fixed"
        if kind not in ("revolute", "prismatic", "fixed"):
            raise ValueError(f"unsupported joint type {kind!r}")
        lim = j.find("limit")
        lo, hi = -math.inf, math.inf
        if lim is not None and j.get("type") != "continuous":
            lo = float(lim.get("lower", "-inf"))
            hi = float(lim.get("upper", "inf"))
        joints.append(RefJoint(j.get("name"), kind, homogeneous(rpy_matrix(rpy), xyz), axis, lo, hi))
    return RefChain(tuple(joints), tip)


def parse_urdf_file(path, tip: str, locked: tuple[str, ...] = ()) -> RefChain:
    """:func:`parse_urdf_chain` on a file."""
    return parse_urdf_chain(Path(path).read_text(), tip, locked)


def joint_motion(j: RefJoint, qj: float) -> np.ndarray:
    """4x4 motion of joint ``j`` at value ``qj``."""
    if j.kind == "revolute":
        return homogeneous(rot_axis_angle(j.axis, qj))
    if j.kind == "prismatic":
        return homogeneous(None, j.axis * qj)
    return np.eye(4)


def forward(chain: RefChain, q, screws: np.ndarray | None = None):
    """Forward kinematics, optionally with clearance screws inserted.

    Args:
        chain: The chain.
        q: Movable-joint values, base to tip.
        screws: ``(n_c, 6)`` screws ``[dr; dt]`` per clearance joint, inserted as
            ``exp(de_j)`` at each clearance frame; None for the nominal chain.

    Returns:
        ``(T_tip, clearance_frames)``: tip pose and the list of nominal clearance
        frames (only meaningful when ``screws`` is None).
    """
    q = np.asarray(q, float)
    T = np.eye(4)
    frames = []
    iq = 0
    ic = 0
    for j in chain.joints:
        T = T @ j.origin
        if j.kind != "fixed":
            T = T @ joint_motion(j, q[iq])
            iq += 1
        if j.kind == "revolute":
            Rm = homogeneous(min_rotation_z_to(j.axis))
            C = T @ Rm
            frames.append(C)
            if screws is not None:
                # insert exp(de) at the clearance frame, then go back to the joint frame
                T = C @ twist_exp(np.asarray(screws[ic], float)) @ inv_h(Rm)
            ic += 1
    if iq != len(q):
        raise ValueError(f"q has {len(q)} entries, chain has {iq} movable joints")
    return T, frames


def linear_map(chain: RefChain, q) -> np.ndarray:
    """``M(q)`` (6, 6 n_c): ``dp = [dp_r; dp_t]`` at the tip origin, base axes."""
    T, frames = forward(chain, q)
    E = homogeneous(None, T[:3, 3])  # tip origin, base axes (N(q) of Eq. 9)
    Einv = inv_h(E)
    return np.hstack([adjoint(Einv @ C) for C in frames])


def exact_error(chain: RefChain, q, screws: np.ndarray) -> np.ndarray:
    """Exact ``[dp_r; dp_t]``: ``dp_t = p' - p``, ``dp_r = log(R' R^T)``."""
    T0, _ = forward(chain, q)
    T1, _ = forward(chain, q, screws)
    return np.concatenate([rot_log(T1[:3, :3] @ T0[:3, :3].T), T1[:3, 3] - T0[:3, 3]])


# --------------------------------------------------------------------------------------
# Random model (CONVENTIONS 2-3).
# --------------------------------------------------------------------------------------
def default_means(n: int, active=None) -> np.ndarray:
    """``(n, 5)`` means of ``(Bz, Bxy, g, bxy, bz)``: the paper's defaults."""
    if active is None:
        active = [True] * n
    return np.array([[BETA_Z_ACTIVE if a else 0.0, BETA_XY, GAMMA, B_XY, B_Z] for a in active])


def screws_from_normals(u: np.ndarray, means: np.ndarray, cov) -> np.ndarray:
    """Screws ``(N, n, 6)`` from standard normals ``u (N, 5n)`` (Eq. 1-3).

    Each parameter is ``mean * (1 + cov * xi)``; screw
    ``[Bxy cos g, Bxy sin g, Bz, bxy cos g, bxy sin g, bz]``.
    """
    u = np.atleast_2d(np.asarray(u, float))
    n = means.shape[0]
    cov = np.broadcast_to(np.asarray(cov, float), (n,))
    xi = u.reshape(u.shape[0], n, 5)
    par = means[None] * (1.0 + cov[None, :, None] * xi)
    Bz, Bxy, g, bxy, bz = (par[..., k] for k in range(5))
    c, s = np.cos(g), np.sin(g)
    return np.stack([Bxy * c, Bxy * s, Bz, bxy * c, bxy * s, bz], axis=-1)


def mc_failure_probability(
    M: np.ndarray,
    means: np.ndarray,
    cov,
    e_max: float,
    *,
    component: str = "translation",
    n_samples: int = 200_000,
    seed: int = 12345,
    chunk: int = 50_000,
) -> tuple[float, float]:
    """Plain Monte Carlo ``P(e_T > e_max)`` with the linear map.

    Returns:
        ``(p_f, standard error)``.
    """
    rng = np.random.Generator(np.random.SFC64(seed))  # deliberately another bit generator
    rows = slice(3, 6) if component == "translation" else slice(0, 3)
    A = M[rows]
    n = means.shape[0]
    fails = 0
    done = 0
    while done < n_samples:
        m = min(chunk, n_samples - done)
        u = rng.standard_normal((m, 5 * n))
        de = screws_from_normals(u, means, cov).reshape(m, 6 * n)
        e = np.linalg.norm(de @ A.T, axis=1)
        fails += int(np.count_nonzero(e > e_max))
        done += m
    p = fails / n_samples
    return p, math.sqrt(max(p * (1.0 - p), 1.0 / n_samples) / n_samples)


# --------------------------------------------------------------------------------------
# The paper's 3R from Table 1 (modified Craig D-H).
# --------------------------------------------------------------------------------------
def dh_craig(alpha: float, a: float, d: float, theta: float) -> np.ndarray:
    """``RotX(alpha) TransX(a) TransZ(d) RotZ(theta)``."""
    rx = homogeneous(rot_axis_angle(np.array([1.0, 0, 0]), alpha))
    tx = homogeneous(None, [a, 0.0, 0.0])
    tz = homogeneous(None, [0.0, 0.0, d])
    rz = homogeneous(rot_axis_angle(np.array([0, 0, 1.0]), theta))
    return rx @ tx @ tz @ rz


def paper_3r_table(a2=A2, d3=D3, d4=D4):
    """Table 1 rows ``(alpha_{j-1}, a_{j-1}, d_j)`` for j = 1..4 (row 4 is P)."""
    h = -math.pi / 2
    return [(0.0, 0.0, 0.0), (h, 0.0, 0.0), (0.0, a2, d3), (h, 0.0, d4)]


def paper_3r_dh_frames(q, a2=A2, d3=D3, d4=D4):
    """D-H frames F_1..F_3 (clearance frames) and F_4 (end effector)."""
    rows = paper_3r_table(a2, d3, d4)
    thetas = list(q) + [0.0]
    T = np.eye(4)
    frames = []
    for (al, a, d), th in zip(rows, thetas, strict=True):
        T = T @ dh_craig(al, a, d, th)
        frames.append(T.copy())
    return frames[:3], frames[3]


def paper_3r_chain(a2=A2, d3=D3, d4=D4) -> RefChain:
    """The 3R as a :class:`RefChain` built from Table 1 (no URDF involved)."""
    rows = paper_3r_table(a2, d3, d4)
    js = []
    lims = [(-100.0, 90.0), (-90.0, 45.0), (-90.0, 90.0)]
    for k, (al, a, d) in enumerate(rows):
        origin = dh_craig(al, a, d, 0.0)
        if k < 3:
            lo, hi = (math.radians(v) for v in lims[k])
            js.append(RefJoint(f"joint{k + 1}", "revolute", origin, np.array([0, 0, 1.0]), lo, hi))
        else:
            js.append(RefJoint("ee_joint", "fixed", origin, np.array([0, 0, 1.0])))
    return RefChain(tuple(js), "ee")


def paper_3r_position(q, a2=A2, d3=D3, d4=D4) -> np.ndarray:
    """Closed-form end-effector position of the 3R (derived by hand from Table 1)."""
    t1, t2, t3 = q
    X = a2 * math.cos(t2) - d4 * math.sin(t2 + t3)
    return np.array(
        [
            math.cos(t1) * X - math.sin(t1) * d3,
            math.sin(t1) * X + math.cos(t1) * d3,
            -a2 * math.sin(t2) - d4 * math.cos(t2 + t3),
        ]
    )


def paper_3r_jacobian(q, a2=A2, d3=D3, d4=D4) -> np.ndarray:
    """Closed-form ``d p / d q`` (3x3) of :func:`paper_3r_position`."""
    t1, t2, t3 = q
    c1, s1 = math.cos(t1), math.sin(t1)
    X = a2 * math.cos(t2) - d4 * math.sin(t2 + t3)
    dX2 = -a2 * math.sin(t2) - d4 * math.cos(t2 + t3)
    dX3 = -d4 * math.cos(t2 + t3)
    return np.array(
        [
            [-s1 * X - c1 * d3, c1 * dX2, c1 * dX3],
            [c1 * X - s1 * d3, s1 * dX2, s1 * dX3],
            [0.0, -a2 * math.cos(t2) + d4 * math.sin(t2 + t3), d4 * math.sin(t2 + t3)],
        ]
    )


# --------------------------------------------------------------------------------------
# Closed loops: re-close a loop numerically after inserting clearance screws.
# --------------------------------------------------------------------------------------
def forward_named(chain: RefChain, qmap: dict, smap: dict | None = None) -> np.ndarray:
    """Tip pose of ``chain`` with joint values and screws given by joint name."""
    q = [qmap[n] for n in chain.movable_names]
    screws = None
    if smap is not None:
        screws = np.array([smap.get(n, np.zeros(6)) for n in chain.clearance_names])
    return forward(chain, q, screws)[0]


def close_loop(
    chain1: RefChain, chain2: RefChain, qmap: dict, passive, smap: dict | None = None
) -> tuple[np.ndarray, np.ndarray, dict]:
    """Solve the passive joints so that the tips of two chains coincide (frame loop).

    Least squares on the 6-D residual ``[p2 - p1; log(R2 R1^T)]`` (with clearance
    screws the out-of-plane part of a planar loop cannot vanish).

    Returns:
        ``(T1, T2, qmap)``: both tip poses and the solved joint values.
    """
    from scipy.optimize import least_squares

    passive = list(passive)

    def tips(x):
        qm = dict(qmap)
        qm.update(zip(passive, x, strict=True))
        return forward_named(chain1, qm, smap), forward_named(chain2, qm, smap), qm

    def res(x):
        T1, T2, _ = tips(x)
        return np.concatenate([T2[:3, 3] - T1[:3, 3], rot_log(T2[:3, :3] @ T1[:3, :3].T)])

    x0 = np.array([qmap[n] for n in passive], float)
    sol = least_squares(res, x0, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15)
    return tips(sol.x)
