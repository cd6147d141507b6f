"""pinclear against an independent implementation of CONVENTIONS 1-5 (tests/reference_impl.py).

The reference was written from CONVENTIONS.md and the paper only (numpy, scipy,
xml.etree; no Pinocchio), and is itself checked against the 3R's closed form from
Table 1 and against its own first-order consistency. pinclear is used as a black box
through its public functions.

Tolerances:
* deterministic maps: both sides are products of fewer than 20 rigid transforms with
  entries of order 1, so round-off is below ~1e-14; we allow 1e-12 (absolute, on
  quantities of order 1 m / 1 rad);
* Monte Carlo: independent streams, ``|a - b| < 4.5 * sqrt(se_a^2 + se_b^2)``.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
import reference_impl as ref  # noqa: E402

import pinclear  # noqa: E402

ATOL = 1e-12
N_MC = 200_000
PANDA_FINGERS = ("panda_finger_joint1", "panda_finger_joint2")


# --------------------------------------------------------------------------------------
# fixtures and helpers
# --------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def reference_arms(robot_3r, robot_ur5, robot_panda):
    """name -> (robot, frame, reference chain parsed from the URDF); the robots are the
    session fixtures of conftest.py."""
    return {
        "paper_3r": (robot_3r, "ee", ref.paper_3r_chain()),
        "ur5": (robot_ur5, "tool0", ref.parse_urdf_file(robot_ur5.urdf_path, "tool0")),
        "panda": (
            robot_panda,
            "panda_hand_tcp",
            ref.parse_urdf_file(robot_panda.urdf_path, "panda_hand_tcp", PANDA_FINGERS),
        ),
    }


def to_pin_q(model, chain, q):
    """Map a configuration in the reference chain's joint order to Pinocchio's q."""
    assert model.nq == model.nv  # revolute-only arms here (test precondition, not user input)
    qp = np.zeros(model.nq)
    for name, v in zip(chain.movable_names, q, strict=True):
        qp[model.joints[model.getJointId(name)].idx_q] = v
    return qp


def random_q(chain, rng):
    lo, hi = chain.limits()
    lo, hi = np.maximum(lo, -math.pi), np.minimum(hi, math.pi)
    return lo + (hi - lo) * rng.random(lo.size)


def combined_ok(a, se_a, b, se_b):
    return abs(a - b) < 4.5 * math.hypot(se_a, se_b)


# --------------------------------------------------------------------------------------
# the reference against the paper's closed form (so the reference itself is right)
# --------------------------------------------------------------------------------------
def test_reference_3r_matches_dh_closed_form():
    rng = np.random.default_rng(10)
    chain = ref.paper_3r_chain()
    for _ in range(5):
        q = random_q(chain, rng)
        T, frames = ref.forward(chain, q)
        dh_frames, dh_ee = ref.paper_3r_dh_frames(q)
        np.testing.assert_allclose(T, dh_ee, atol=ATOL)
        for C, F in zip(frames, dh_frames, strict=True):
            np.testing.assert_allclose(C, F, atol=ATOL)
        np.testing.assert_allclose(T[:3, 3], ref.paper_3r_position(q), atol=ATOL)
        # dp_t / dBz_j is the positioning Jacobian column j (rotation about z_j at o_j);
        # dp_t / dbz_j is z_j; dp_r / dBz_j is z_j.
        M = ref.linear_map(chain, q)
        J = ref.paper_3r_jacobian(q)
        for j in range(3):
            z = frames[j][:3, 2]
            np.testing.assert_allclose(M[3:, 6 * j + 2], J[:, j], atol=ATOL)
            np.testing.assert_allclose(M[3:, 6 * j + 5], z, atol=ATOL)
            np.testing.assert_allclose(M[:3, 6 * j + 2], z, atol=ATOL)
            np.testing.assert_allclose(M[:3, 6 * j + 3 : 6 * j + 6], 0.0, atol=ATOL)
    # the URDF the reference parses for the 3R gives the same chain as the D-H table
    chain_u = ref.parse_urdf_chain(pinclear.load_robot("paper_3r").urdf_xml, "ee")
    q = random_q(chain, rng)
    np.testing.assert_allclose(ref.linear_map(chain_u, q), ref.linear_map(chain, q), atol=ATOL)


def test_reference_exact_is_first_order_consistent(reference_arms):
    """||exact(t de) - M t de|| = O(t^2): the ratio to t^2 converges."""
    rng = np.random.default_rng(11)
    for name, (_, _, chain) in reference_arms.items():
        q = random_q(chain, rng)
        de = rng.normal(size=(len(chain.clearance_names), 6))
        M = ref.linear_map(chain, q)
        c = []
        for t in (1e-2, 1e-3):
            d = ref.exact_error(chain, q, t * de) - M @ (t * de).ravel()
            c.append(np.linalg.norm(d) / t**2)
        # the t^2 coefficient changes by O(t) between the two scales
        assert abs(c[0] - c[1]) < 0.05 * c[1] + 1e-6, (name, c)


# --------------------------------------------------------------------------------------
# deterministic maps
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["paper_3r", "ur5", "panda"])
def test_clearance_joints_match(reference_arms, name):
    robot, frame, chain = reference_arms[name]
    got = tuple(j.name for j in pinclear.clearance_joints(robot.model, frame))
    assert got == chain.clearance_names


@pytest.mark.parametrize("name", ["paper_3r", "ur5", "panda"])
def test_error_map_matches_reference(reference_arms, name):
    robot, frame, chain = reference_arms[name]
    model = robot.model
    data = model.createData()
    rng = np.random.default_rng(20)
    for _ in range(6):
        q = random_q(chain, rng)
        M = pinclear.error_map(model, data, to_pin_q(model, chain, q), frame)
        Mr = ref.linear_map(chain, q)
        assert M.shape == Mr.shape == (6, 6 * len(chain.clearance_names))
        np.testing.assert_allclose(M, Mr, atol=ATOL, rtol=0)


@pytest.mark.parametrize("name", ["paper_3r", "ur5", "panda"])
@pytest.mark.parametrize("scale", [1e-3, 0.3])
def test_exact_error_matches_reference(reference_arms, name, scale):
    """Nonlinear error for realistic (1e-3) and large (0.3 rad / 0.3 m) screws."""
    robot, frame, chain = reference_arms[name]
    model = robot.model
    data = model.createData()
    rng = np.random.default_rng(21)
    n = len(chain.clearance_names)
    for _ in range(3):
        q = random_q(chain, rng)
        qp = to_pin_q(model, chain, q)
        S = scale * rng.normal(size=(4, n, 6))
        want = np.array([ref.exact_error(chain, q, s) for s in S])
        assert np.all(np.linalg.norm(want[:, :3], axis=1) < 3.0)  # away from the log3 cut
        got1 = np.array([pinclear.exact_error(model, data, qp, frame, s) for s in S])
        gotN = pinclear.exact_errors(model, data, qp, frame, S)
        tol = ATOL * max(1.0, scale * 10)
        np.testing.assert_allclose(got1, want, atol=tol, rtol=0)
        np.testing.assert_allclose(gotN, want, atol=tol, rtol=0)


# --------------------------------------------------------------------------------------
# random model
# --------------------------------------------------------------------------------------
D = math.radians

TOML_3R = """
[default]
beta_xy_deg = 0.15
cov = 0.25
[joints.joint1]
cov = 0.5
b_z = 2e-5
[joints.joint2]
b_xy = 1e-4
gamma_deg = 90
beta_z_deg = 0.02
[joints.joint3]
passive = true
"""
# my reading: overrides merge onto [default] (not onto the paper's values); a passive
# joint without an explicit beta_z gets beta_z = 0 (CONVENTIONS 4)
MEANS_3R = np.array(
    [
        [D(0.05), D(0.15), D(180), 5e-5, 2e-5],
        [D(0.02), D(0.15), D(90), 1e-4, 5e-5],
        [0.0, D(0.15), D(180), 5e-5, 5e-5],
    ]
)
COV_3R = np.array([0.5, 0.25, 0.25])

TOML_UR5 = """
[default]
b_xy = 3e-5
gamma_deg = 120
[joints.elbow_joint]
beta_xy_deg = 0.3
cov = 0.1
"""
MEANS_UR5 = np.array([[D(0.05), D(0.1), D(120), 3e-5, 5e-5]] * 6)
MEANS_UR5[2, 1] = D(0.3)
COV_UR5 = np.array([1 / 3, 1 / 3, 0.1, 1 / 3, 1 / 3, 1 / 3])


def spec_and_means(kind, n, robot_name):
    """(pinclear spec or None, reference means, reference cov)."""
    if kind == "default":
        return None, ref.default_means(n), np.full(n, ref.COV)
    if kind == "cov0.2":
        spec = pinclear.ClearanceSpec(default=pinclear.JointClearance(cov=0.2))
        return spec, ref.default_means(n), np.full(n, 0.2)
    if kind == "toml":
        if robot_name == "paper_3r":
            return pinclear.parse_clearance_toml(TOML_3R), MEANS_3R, COV_3R
        return pinclear.parse_clearance_toml(TOML_UR5), MEANS_UR5, COV_UR5
    raise ValueError(kind)


@pytest.mark.parametrize("kind", ["default", "cov0.2", "toml"])
@pytest.mark.parametrize("name", ["paper_3r", "ur5"])
def test_screws_match_reference(reference_arms, name, kind):
    _, _, chain = reference_arms[name]
    names = list(chain.clearance_names)
    n = len(names)
    spec, means, cov = spec_and_means(kind, n, name)
    rc = (spec or pinclear.ClearanceSpec()).resolve(names)
    rng = np.random.default_rng(30)
    u = rng.normal(size=(50, 5 * n)) * 2.0
    np.testing.assert_allclose(rc.screws(u), ref.screws_from_normals(u, means, cov), atol=1e-15, rtol=1e-13)
    # a single sample, and the mean point u = 0 gives the screw of the means
    s0 = rc.screws(np.zeros(5 * n))
    np.testing.assert_allclose(
        np.reshape(s0, (n, 6)), ref.screws_from_normals(np.zeros((1, 5 * n)), means, cov)[0], atol=1e-16
    )


# --------------------------------------------------------------------------------------
# failure probability: pinclear vs the reference's own Monte Carlo
# --------------------------------------------------------------------------------------
Q_3R = ([0.3, -1.0, -1.2], [1.0, 0.5, -1.3])
Q_UR5 = ([0.0, -1.2, 1.4, -0.6, 1.3, 0.2], [1.0, -2.0, -1.0, 0.5, -0.7, 2.0])

PF_CASES = (
    [("paper_3r", q, k, "translation", 1e-3) for q in Q_3R for k in ("default", "toml")]
    # a smaller cov concentrates the error: a smaller e_max keeps p_f informative
    + [("paper_3r", q, "cov0.2", "translation", 8e-4) for q in Q_3R]
    + [("paper_3r", Q_3R[0], "default", "rotation", 4e-3), ("paper_3r", Q_3R[1], "default", "rotation", 5e-3)]
    + [("ur5", q, k, "translation", 2.5e-3) for q in Q_UR5 for k in ("default", "toml", "cov0.2")]
    + [("ur5", q, "default", "rotation", 6e-3) for q in Q_UR5]
)


@pytest.mark.parametrize("name,q,kind,component,e_max", PF_CASES)
def test_pf_mc_matches_reference(reference_arms, name, q, kind, component, e_max):
    robot, frame, chain = reference_arms[name]
    model = robot.model
    n = len(chain.clearance_names)
    spec, means, cov = spec_and_means(kind, n, name)
    M = ref.linear_map(chain, q)
    p_ref, se_ref = ref.mc_failure_probability(
        M, means, cov, e_max, component=component, n_samples=N_MC, seed=777
    )
    assert 0.005 < p_ref < 0.95  # the case is informative (not a test of pinclear)
    res = pinclear.failure_probability(
        model,
        model.createData(),
        to_pin_q(model, chain, q),
        frame,
        clearance=spec,
        e_max=e_max,
        component=component,
        n_samples=N_MC,
        seed=5,
    )
    assert res.n_samples == N_MC
    assert combined_ok(res.p_f, res.std_error, p_ref, se_ref), (res.p_f, res.std_error, p_ref, se_ref)


def test_pf_exact_error_mc_matches_linear_reference(reference_arms):
    """The linear p_f is what the exact kinematics give, to within the MC error."""
    robot, frame, chain = reference_arms["paper_3r"]
    q = Q_3R[0]
    n = 3
    rng = np.random.Generator(np.random.PCG64DXSM(99))
    N = 40_000
    u = rng.standard_normal((N, 5 * n))
    S = ref.screws_from_normals(u, ref.default_means(n), ref.COV)
    model = robot.model
    E = pinclear.exact_errors(model, model.createData(), to_pin_q(model, chain, q), frame, S)
    M = ref.linear_map(chain, q)
    L = S.reshape(N, 6 * n) @ M.T
    # second-order terms are O(|dr|) ~ a few 1e-3 relative: far below the MC resolution
    rel = np.linalg.norm(E - L, axis=1) / np.linalg.norm(L, axis=1)
    assert np.quantile(rel, 0.99) < 2e-2
    p_exact = np.mean(np.linalg.norm(E[:, 3:], axis=1) > 1e-3)
    p_ref, se_ref = ref.mc_failure_probability(M, ref.default_means(n), ref.COV, 1e-3, n_samples=N_MC)
    se_e = math.sqrt(p_exact * (1 - p_exact) / N)
    assert combined_ok(p_exact, se_e, p_ref, se_ref)


# --------------------------------------------------------------------------------------
# other methods with error bars
# --------------------------------------------------------------------------------------
METHOD_CASES = [
    ("paper_3r", Q_3R[0], "translation", 1e-3),
    ("paper_3r", [0.0, 0.0, 0.0], "translation", 1e-3),  # small p_f (~2e-4)
    ("ur5", Q_UR5[0], "translation", 2.5e-3),
]


@pytest.mark.parametrize("method", ["is", "exact"])
@pytest.mark.parametrize("name,q,component,e_max", METHOD_CASES)
def test_pf_method_matches_reference(reference_arms, method, name, q, component, e_max):
    if method not in pinclear.reliability.available_methods():
        pytest.skip(f"method {method!r} not available")
    robot, frame, chain = reference_arms[name]
    model = robot.model
    n = len(chain.clearance_names)
    M = ref.linear_map(chain, q)
    n_ref = 1_000_000 if name == "paper_3r" and q == [0.0, 0.0, 0.0] else N_MC
    p_ref, se_ref = ref.mc_failure_probability(
        M, ref.default_means(n), ref.COV, e_max, component=component, n_samples=n_ref, seed=778
    )
    res = pinclear.failure_probability(
        model,
        model.createData(),
        to_pin_q(model, chain, q),
        frame,
        e_max=e_max,
        component=component,
        method=method,
        seed=6,
        target_cov=0.02,
    )
    assert res.std_error is not None and res.std_error > 0
    assert combined_ok(res.p_f, res.std_error, p_ref, se_ref), (res.p_f, res.std_error, p_ref, se_ref)


# --------------------------------------------------------------------------------------
# closed chain: the paper's 5R, "closure" rule, against a numerical re-closure
# --------------------------------------------------------------------------------------
def test_closure_5r_matches_numerical_reclosure():
    from pinclear import load_mechanism

    mech = load_mechanism("paper_5r", e_max=2e-4, rule="closure")
    pose = mech.pose([1.9, 1.2])
    ls, info = mech.limit_state_at(pose.q), pose.info
    urdf = (Path(__file__).resolve().parent.parent / "urdf" / "paper_5r.urdf").read_text()
    c1 = ref.parse_urdf_chain(urdf, "chain1_P")
    c2 = ref.parse_urdf_chain(urdf, "chain2_P")
    names = ["chain1_active", "chain1_passive", "chain2_active", "chain2_passive", "chain2_pin_P"]
    active = [True, False, True, False, False]
    passive = [nm for nm, a in zip(names, active, strict=True) if not a]
    qmap = dict(zip(names, info["q"], strict=True))  # Pinocchio order = URDF order for this file
    # the assembled configuration closes the loop (also checks the name order)
    T1, T2 = ref.forward_named(c1, qmap), ref.forward_named(c2, qmap)
    np.testing.assert_allclose(T1, T2, atol=1e-9)
    np.testing.assert_allclose(T2[:3, 3], info["ee_position"], atol=1e-12)
    p0 = T2[:3, 3]

    R0 = T2[:3, :3]

    def platform_error(smap=None, dq=None):
        """Re-closed loop: [dp_r; dp_t] of the platform midway between the chain ends,
        and dp_t of the end-effector frame's own chain end."""
        qm = dict(qmap)
        for nm, v in (dq or {}).items():
            qm[nm] += v
        T1, T2, _ = ref.close_loop(c1, c2, qm, passive, smap)
        mid_t = 0.5 * (T1[:3, 3] + T2[:3, 3]) - p0
        mid_r = 0.5 * (ref.rot_log(T1[:3, :3] @ R0.T) + ref.rot_log(T2[:3, :3] @ R0.T))
        return np.concatenate([mid_r, mid_t]), T2[:3, 3] - p0

    # first-order map by central differences of the re-closed loop (error O(h^2))
    h = 1e-6
    cols_mid, cols_end2 = [], []
    for _j, nm in enumerate(names):
        for c in range(6):
            s = np.zeros(6)
            s[c] = h
            (mp, ep), (mm, em) = platform_error({nm: s}), platform_error({nm: -s})
            cols_mid.append((mp - mm) / (2 * h))
            cols_end2.append((ep - em) / (2 * h))
    M_mid, M_end2 = np.array(cols_mid).T, np.array(cols_end2).T
    M_pin = ls.error_model.matrix
    assert M_pin.shape == (6, 30)
    # solver tolerance ~1e-15 / h plus O(h^2) -> 1e-8 on entries of order 1
    tol = 1e-7
    # in the plane (x, y, rot z) the loop closes exactly: both readings agree with pinclear
    np.testing.assert_allclose(M_pin[[2, 3, 4]], M_mid[[2, 3, 4]], atol=tol)
    np.testing.assert_allclose(M_pin[[3, 4]], M_end2[:2], atol=tol)
    # out of the plane nothing can absorb the error; pinclear's least-squares platform
    # pose sits midway between the two chain ends (z, rot x, rot y)
    np.testing.assert_allclose(M_pin[[0, 1, 5]], M_mid[[0, 1, 5]], atol=tol)
    # actuator errors
    A_mid = []
    for nm in ("chain1_active", "chain2_active"):
        (mp, _), (mm, _) = platform_error(dq={nm: h}), platform_error(dq={nm: -h})
        A_mid.append((mp - mm) / (2 * h))
    np.testing.assert_allclose(ls.error_model.actuator_matrix, np.array(A_mid).T, atol=tol)

    # the public limit state: errors(u) for the paper's random model, against the
    # re-closed loop at screws scaled by t (central difference: O(t^2) relative)
    means = ref.default_means(5, active)
    rng = np.random.default_rng(40)
    n_u = ls.dim
    assert n_u == 25 + 2  # 5 screws of 5 normals, then the 2 actuator errors
    u = rng.normal(size=(3, n_u))
    got = ls.errors(u)
    S = ref.screws_from_normals(u[:, :25], means, ref.COV)
    t = 1e-2
    for k in range(u.shape[0]):
        (mp, _), (mm, _) = (
            platform_error(dict(zip(names, sg * t * S[k], strict=True))) for sg in (1.0, -1.0)
        )
        lin = (mp - mm)[3:] / (2 * t)
        np.testing.assert_allclose(got[k], lin, atol=1e-5 * np.abs(got[k]).max())


# --------------------------------------------------------------------------------------
# unusual axes (-z, x, unaligned, -y), a prismatic joint and fixed joints with rpy
# --------------------------------------------------------------------------------------
ODD_URDF = """<?xml version="1.0"?>
<robot name="odd">
  <link name="base"/><link name="l1"/><link name="l2"/><link name="l3"/><link name="l4"/>
  <link name="l5"/><link name="mid"/><link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0.1 -0.05 0.2" rpy="0.3 -0.2 0.7"/><axis xyz="0 0 -1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 0.2 0.05" rpy="0 0.5 0"/><axis xyz="1 0 0"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="slide" type="prismatic"><parent link="l2"/><child link="l3"/>
    <origin xyz="0.05 0 0.1" rpy="0 0 0.4"/><axis xyz="0 1 0"/>
    <limit lower="-0.1" upper="0.1" effort="1" velocity="1"/></joint>
  <joint name="j3" type="revolute"><parent link="l3"/><child link="l4"/>
    <origin xyz="0.3 0 0" rpy="-0.4 0 0.2"/><axis xyz="0.6 0 0.8"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="fix" type="fixed"><parent link="l4"/><child link="mid"/>
    <origin xyz="0 0.1 0.05" rpy="0.2 0.1 -0.3"/></joint>
  <joint name="j4" type="continuous"><parent link="mid"/><child link="l5"/>
    <origin xyz="0.1 0.1 0" rpy="0 0 0"/><axis xyz="0 -1 0"/></joint>
  <joint name="tipj" type="fixed"><parent link="l5"/><child link="tip"/>
    <origin xyz="0.05 0.02 0.15" rpy="1.0 0 0.5"/></joint>
</robot>
"""


def test_odd_axes_match_reference(tmp_path):
    path = tmp_path / "odd.urdf"
    path.write_text(ODD_URDF)
    robot = pinclear.load_robot(str(path))
    model = robot.model
    chain = ref.parse_urdf_chain(ODD_URDF, "tip")
    assert chain.clearance_names == ("j1", "j2", "j3", "j4")  # not the prismatic joint
    got = tuple(j.name for j in pinclear.clearance_joints(model, "tip"))
    assert got == chain.clearance_names
    # the -z rule of CONVENTIONS 1: pi about x
    np.testing.assert_allclose(
        ref.min_rotation_z_to(np.array([0, 0, -1.0])), np.diag([1.0, -1, -1]), atol=1e-15
    )
    data = model.createData()
    rng = np.random.default_rng(50)
    for _ in range(4):
        q = rng.uniform(-2.0, 2.0, 5)
        q[2] = rng.uniform(-0.1, 0.1)
        qp = np.zeros(model.nq)
        for name, v in zip(chain.movable_names, q, strict=True):
            jm = model.joints[model.getJointId(name)]
            if jm.nq == 2:  # continuous joint: (cos, sin)
                qp[jm.idx_q : jm.idx_q + 2] = (math.cos(v), math.sin(v))
            else:
                qp[jm.idx_q] = v
        np.testing.assert_allclose(
            pinclear.error_map(model, data, qp, "tip"), ref.linear_map(chain, q), atol=ATOL
        )
        S = 0.2 * rng.normal(size=(2, 4, 6))
        want = np.array([ref.exact_error(chain, q, s) for s in S])
        np.testing.assert_allclose(pinclear.exact_errors(model, data, qp, "tip", S), want, atol=1e-11)
