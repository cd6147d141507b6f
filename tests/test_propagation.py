"""Error propagation: the linear map M(q) against exact nonlinear kinematics,
finite differences and an independent D-H computation of the paper's Eq. 7-10."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from conftest import random_q

from pinclear.clearance import ClearanceSpec
from pinclear.errors import BadConfigurationError, UnknownFrameError, UnsupportedJointError
from pinclear.mechanisms.serial.propagation import (
    clearance_joints,
    configuration,
    error_map,
    exact_error,
    exact_errors,
    to_paper_order,
)


def _screws(model, frame, n, seed):
    joints = clearance_joints(model, frame)
    res = ClearanceSpec().resolve([j.name for j in joints])
    return joints, res.sample_screws(n, np.random.default_rng(seed))


def test_linear_error_agrees_with_exact_to_first_order(arms):
    """Relative difference is O(|de|): scaling the screws by 1/10 divides it by ~10."""
    rng = np.random.default_rng(0)
    for robot, frame in arms:
        model, data = robot.model, robot.data
        for trial in range(3):
            q = random_q(model, rng)
            joints, screws = _screws(model, frame, 1, 10 + trial)
            m = error_map(model, data, q, frame, joints=joints)
            rel = []
            for scale in (10.0, 1.0, 0.1):
                de = scale * screws[0]
                lin = m @ de.ravel()
                ex = exact_error(model, data, q, frame, de, joints=joints)
                rel.append(np.linalg.norm(lin - ex) / np.linalg.norm(ex))
            assert rel[1] < 0.02, (robot.name, rel)
            ratios = [rel[0] / rel[1], rel[1] / rel[2]]
            assert all(7.0 < r < 13.0 for r in ratios), (robot.name, rel)


def test_error_map_is_the_derivative_of_the_exact_error(arms):
    rng = np.random.default_rng(1)
    h = 1e-7
    for robot, frame in arms:
        model, data = robot.model, robot.data
        q = random_q(model, rng)
        joints = clearance_joints(model, frame)
        m = error_map(model, data, q, frame, joints=joints)
        fd = np.zeros_like(m)
        for k in range(m.shape[1]):
            e = np.zeros(m.shape[1])
            e[k] = h
            plus = exact_error(model, data, q, frame, e.reshape(-1, 6), joints=joints)
            minus = exact_error(model, data, q, frame, -e.reshape(-1, 6), joints=joints)
            fd[:, k] = (plus - minus) / (2 * h)
        np.testing.assert_allclose(m, fd, atol=1e-7 * max(1.0, np.abs(m).max()))


def _dh(alpha, a, d, theta):
    ca, sa, ct, st = math.cos(alpha), math.sin(alpha), math.cos(theta), math.sin(theta)
    return np.array(
        [[ct, -st, 0, a], [st * ca, ct * ca, -sa, -sa * d], [st * sa, ct * sa, ca, ca * d], [0, 0, 0, 1]]
    )


def _adjoint_paper(t):
    """adj(S) of the paper's Eq. 7, angular rows first."""
    r, p = t[:3, :3], t[:3, 3]
    skew = np.array([[0, -p[2], p[1]], [p[2], 0, -p[0]], [-p[1], p[0], 0]])
    out = np.zeros((6, 6))
    out[:3, :3] = r
    out[3:, :3] = skew @ r
    out[3:, 3:] = r
    return out


def test_3r_error_map_matches_the_papers_eq_10_from_dh(robot_3r):
    """Eq. 10 written out with D-H matrices, adjoints and N, independent of Pinocchio."""
    model, data = robot_3r.model, robot_3r.data
    a2, d3, d4 = 0.15, 0.01, 0.10
    h = -math.pi / 2
    rng = np.random.default_rng(2)
    for _ in range(4):
        q = random_q(model, rng)
        s = [_dh(0, 0, 0, q[0]), _dh(h, 0, 0, q[1]), _dh(0, a2, d3, q[2]), _dh(h, 0, d4, 0)]
        t_ee = s[0] @ s[1] @ s[2] @ s[3]
        n = np.zeros((6, 6))
        n[:3, :3] = n[3:, 3:] = t_ee[:3, :3]
        blocks = []
        for j in range(3):
            # joint j+1 sits on the frame after s[0..j]; Eq. 8: prod_{k=n_f}^{j+1} adj(S_k)^-1
            prod = np.eye(6)
            for k in range(3, j, -1):
                prod = prod @ np.linalg.inv(_adjoint_paper(s[k]))
            blocks.append(n @ prod)
        expect = np.hstack(blocks)
        got = error_map(model, data, q, "ee")
        np.testing.assert_allclose(got, expect, atol=1e-12)


def test_batched_exact_errors_equal_the_pinocchio_walk(arms):
    rng = np.random.default_rng(4)
    for robot, frame in arms:
        model, data = robot.model, robot.data
        q = random_q(model, rng)
        joints, screws = _screws(model, frame, 6, 5)
        screws *= 50.0  # large screws: exercise the non-linear part
        batch = exact_errors(model, data, q, frame, screws, joints=joints)
        for k in range(len(screws)):
            single = exact_error(model, data, q, frame, screws[k], joints=joints)
            np.testing.assert_allclose(batch[k], single, atol=1e-13)


def test_clearance_frame_z_is_the_joint_axis(robot_ur5):
    """UR5 joints turn about y: the clearance frame's z must be the world joint axis."""
    model, data = robot_ur5.model, robot_ur5.data
    q = random_q(model, np.random.default_rng(6))
    pin.computeJointJacobians(model, data, q)
    for cj in clearance_joints(model, "tool0"):
        world_axis = pin.getJointJacobian(model, data, cj.joint_id, pin.WORLD)[3:, cj.joint_id - 1]
        oc = data.oMi[cj.joint_id] * cj.align
        np.testing.assert_allclose(oc.rotation[:, 2], world_axis, atol=1e-12)


def test_minus_z_axis_and_continuous_joints(tmp_path):
    urdf = """<robot name="t"><link name="b"/><link name="l1"/><link name="l2"/><link name="e"/>
    <joint name="j1" type="revolute"><parent link="b"/><child link="l1"/><axis xyz="0 0 -1"/>
      <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
    <joint name="j2" type="continuous"><parent link="l1"/><child link="l2"/>
      <origin xyz="0.2 0 0"/><axis xyz="0.6 0.8 0"/></joint>
    <joint name="f" type="fixed"><parent link="l2"/><child link="e"/><origin xyz="0.1 0.05 0"/></joint>
    </robot>"""
    model = pin.buildModelFromXML(urdf)
    joints = clearance_joints(model, "e")
    np.testing.assert_allclose(joints[0].align.rotation, np.diag([1.0, -1.0, -1.0]))
    q = configuration(model, [0.3, 1.2])  # one angle per DoF for the continuous joint
    np.testing.assert_allclose(q, [0.3, math.cos(1.2), math.sin(1.2)])
    data = model.createData()
    m = error_map(model, data, q, "e")
    de = 1e-5 * np.random.default_rng(0).standard_normal((2, 6))
    ex = exact_error(model, data, q, "e", de)
    assert np.linalg.norm(m @ de.ravel() - ex) < 1e-3 * np.linalg.norm(ex)


def test_prismatic_joints_carry_no_clearance_unless_named():
    urdf = """<robot name="t"><link name="b"/><link name="l1"/><link name="e"/>
    <joint name="s" type="prismatic"><parent link="b"/><child link="l1"/><axis xyz="1 0 0"/>
      <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
    <joint name="f" type="fixed"><parent link="l1"/><child link="e"/></joint></robot>"""
    model = pin.buildModelFromXML(urdf)
    assert clearance_joints(model, "e") == ()
    assert [j.kind for j in clearance_joints(model, "e", include=["s"])] == ["prismatic"]


def test_unsupported_joint_types_are_named():
    model = pin.Model()
    model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    model.addFrame(pin.Frame("tip", 1, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    with pytest.raises(UnsupportedJointError, match="ball"):
        clearance_joints(model, "tip")


def test_bad_configuration_and_frame(robot_3r):
    model, data = robot_3r.model, robot_3r.data
    with pytest.raises(BadConfigurationError, match="needs 3"):
        error_map(model, data, [0.1, 0.2], "ee")
    with pytest.raises(BadConfigurationError, match="non-finite"):
        error_map(model, data, [0.1, np.nan, 0.0], "ee")
    with pytest.raises(UnknownFrameError, match="'ee'"):
        error_map(model, data, [0.1, 0.2, 0.3], "tool")


def test_order_conversion_is_an_involution():
    a = np.arange(36.0).reshape(6, 6)
    np.testing.assert_array_equal(to_paper_order(to_paper_order(a)), a)
    v = np.arange(6.0)
    np.testing.assert_array_equal(to_paper_order(v), [3, 4, 5, 0, 1, 2])


def test_continuous_joint_needs_a_unit_cos_sin_pair():
    urdf = """<robot name="t"><link name="b"/><link name="l1"/><link name="e"/>
    <joint name="c" type="continuous"><parent link="b"/><child link="l1"/><axis xyz="0 0 1"/></joint>
    <joint name="f" type="fixed"><parent link="l1"/><child link="e"/><origin xyz="0.1 0 0"/></joint>
    </robot>"""
    model = pin.buildModelFromXML(urdf)
    with pytest.raises(BadConfigurationError, match="norm 5"):
        configuration(model, [3.0, 4.0])
    np.testing.assert_allclose(configuration(model, [0.6, 0.8]), [0.6, 0.8])
