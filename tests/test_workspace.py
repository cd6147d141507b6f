"""Regions, quadrature weights, joint-space weights and inverse kinematics."""

import math

import numpy as np
import pinocchio as pin
import pytest

from pinclear.errors import BadRegionError
from pinclear.mechanisms.serial import SerialMechanism, solve_positions
from pinclear.paper import paper_3r_torus, paper_3r_torus_parameters
from pinclear.paper.models import paper_3r_urdf
from pinclear.workspace import (
    Box,
    JointBox,
    PointSet,
    Sphere,
    TorusPart,
    Trajectory,
    rule_1d,
    volume_factor,
)


@pytest.fixture(scope="module")
def arm():
    model = pin.buildModelFromXML(paper_3r_urdf())
    return model, model.createData()


@pytest.mark.parametrize("kind", ["gauss", "midpoint"])
def test_rules_integrate_polynomials(kind):
    r = rule_1d(kind, 7, -0.3, 1.1)
    exact = (1.1**3 - (-0.3) ** 3) / 3.0
    assert r.weights.sum() == pytest.approx(1.4, rel=1e-14)
    assert r.weights_low.sum() == pytest.approx(1.4, rel=1e-12)
    assert r.weights_low @ r.nodes**2 == pytest.approx(exact, rel=1e-12)  # low rule: degree >= 3
    if kind == "gauss":
        assert r.weights @ r.nodes**13 == pytest.approx((1.1**14 - 0.3**14) / 14, rel=1e-12)


def test_box_and_sphere_volumes():
    box = Box([0, -0.1, 0.2], [0.3, 0.1, 0.25], n=(3, 4, 2))
    q = box.quadrature()
    assert q.weight_sum == pytest.approx(0.3 * 0.2 * 0.05, rel=1e-13)
    assert np.all(q.points >= box.lower) and np.all(q.points <= box.upper)
    s = Sphere((0.1, 0, 0), 0.2, n=(3, 4, 6))
    qs = s.quadrature()
    assert qs.weight_sum == pytest.approx(4 / 3 * math.pi * 0.2**3, rel=1e-13)
    assert np.all(np.linalg.norm(qs.points - [0.1, 0, 0], axis=1) <= 0.2)
    # x^2 over the ball: 4 pi r^5 / 15
    x2 = qs.weights @ (qs.points[:, 1] ** 2)
    assert x2 == pytest.approx(4 * math.pi * 0.2**5 / 15, rel=1e-10)


@pytest.mark.parametrize("a2", [0.05, 0.125, 0.15, 0.24])
def test_torus_weights_integrate_to_eq18(a2):
    d4 = 0.25 - a2
    reg = paper_3r_torus(a2, d4, n=(3, 6, 5))
    r_w, c_w = paper_3r_torus_parameters(a2, d4)
    eq18 = math.pi * r_w**2 * c_w * math.pi
    q = reg.quadrature()
    assert q.weight_sum == pytest.approx(eq18, rel=1e-13)
    # every point lies in the tube: distance to the tube circle <= r_w
    rad = np.hypot(q.points[:, 0], q.points[:, 1])
    assert np.all(np.hypot(rad - c_w, q.points[:, 2]) <= r_w * (1 + 1e-12))
    # the z-moment of inertia about the plane z=0 of a full torus part: pi r^4 c theta / 4
    iz = q.weights @ q.points[:, 2] ** 2
    assert iz == pytest.approx(math.pi * r_w**4 * c_w * math.pi / 4, rel=1e-10)


def test_torus_reading_inscribed_in_reachable_shell():
    for a2 in np.linspace(0.01, 0.24, 24):
        d4 = 0.25 - a2
        r_w, c_w = paper_3r_torus_parameters(a2, d4)
        assert abs(a2 - d4) <= c_w - r_w and c_w + r_w <= a2 + d4


def test_trajectory_weights_are_arc_length():
    pts = np.array([[0, 0, 0], [0.1, 0, 0], [0.1, 0.2, 0], [0.1, 0.2, 0.2]], float)
    q = Trajectory(pts).quadrature()
    assert q.weight_sum == pytest.approx(0.5)
    assert q.weights_low.sum() == pytest.approx(0.1 + np.hypot(0.2, 0.0) + 0.2, rel=0.5)


@pytest.mark.parametrize(
    "bad",
    [
        lambda: Box([0, 0, 0], [0.1, 0.0, 0.1]),
        lambda: Sphere((0, 0, 0), 0.0),
        lambda: TorusPart(0.1, 0.2, 1.0),
        lambda: TorusPart(0.1, 0.02, 7.0),
        lambda: PointSet(np.zeros((0, 3))),
        lambda: PointSet(np.zeros((2, 3)), weights=[1.0]),
        lambda: PointSet(np.zeros((2, 3)), weights=[0.0, 0.0]).quadrature(),
        lambda: Trajectory(np.zeros((3, 3))).quadrature(),
        lambda: rule_1d("simpson", 3, 0, 1),
        lambda: paper_3r_torus(0.0, 0.25),
    ],
)
def test_bad_regions_raise(bad):
    with pytest.raises(BadRegionError):
        bad()


def test_volume_factor_matches_finite_difference_volume(arm):
    """|det J| is the task volume of a small joint cube (finite differences of FK)."""
    model, data = arm
    fid = model.getFrameId("ee")
    q0 = np.array([0.3, -0.4, 0.5])
    h = 1e-6

    def fk(q):
        pin.framesForwardKinematics(model, data, q)
        return data.oMf[fid].translation.copy()

    jac = np.column_stack([(fk(q0 + h * e) - fk(q0 - h * e)) / (2 * h) for e in np.eye(3)])
    j = pin.computeFrameJacobian(model, data, q0, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
    assert volume_factor(j) == pytest.approx(abs(np.linalg.det(jac)), rel=1e-6)
    wide = np.hstack([jac, jac[:, :1]])
    assert volume_factor(wide) == pytest.approx(math.sqrt(np.linalg.det(wide @ wide.T)), rel=1e-9)


def test_joint_box_weights_give_task_volume(arm):
    """Joint grid weighted by |det J| integrates the task-space volume of the image.

    Closed form for the 3R (one branch under the limits): the image of the
    joint box with theta1 in [a, b] has volume (b - a) * int int |det J| dth2 dth3,
    compared with a fine Monte Carlo of the same integral over joint space.
    """
    model, data = arm
    q = JointBox(n=(2, 14, 14)).quadrature(model=model, frame="ee")
    rng = np.random.default_rng(3)
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    qs = lo + rng.random((4000, 3)) * (hi - lo)
    fid = model.getFrameId("ee")
    dets = [
        abs(np.linalg.det(pin.computeFrameJacobian(model, data, x, fid, pin.LOCAL_WORLD_ALIGNED)[:3]))
        for x in qs
    ]
    vol = np.prod(hi - lo)
    mc, se = vol * np.mean(dets), vol * np.std(dets) / math.sqrt(len(dets))
    assert abs(q.weight_sum - mc) < 4.5 * se + 1e-3 * mc


def test_ik_reaches_points_and_reports_failures(arm):
    model, data = arm
    pts = paper_3r_torus(0.15, 0.10, n=(2, 4, 5)).quadrature().points
    far = np.array([[1.0, 0.0, 0.0]])
    res = solve_positions(model, data, "ee", np.vstack([pts, far]))
    assert res.n_failed == 1 and not res.success[-1]
    fid = model.getFrameId("ee")
    for q, p in zip(res.configurations[:-1], pts, strict=True):
        pin.framesForwardKinematics(model, data, q)
        assert np.linalg.norm(data.oMf[fid].translation - p) < 1e-7
        assert np.all(q >= model.lowerPositionLimit - 1e-9)
        assert np.all(q <= model.upperPositionLimit + 1e-9)
    # consistent branch: theta3 within limits leaves one elbow (cos theta3 >= 0)
    assert np.all(np.cos(res.configurations[:-1, 2]) >= 0)
    assert "1 of 41" in res.failure_message()


def test_mechanism_limit_state_equals_builder(arm):
    from pinclear.mechanisms.serial import clearance_limit_state

    model, data = arm
    mech = SerialMechanism(model, "ee", e_max=5e-4)
    q = np.array([0.2, -0.3, 0.4])
    a = mech.limit_state_at(q)
    b = clearance_limit_state(model, data, q, "ee", e_max=5e-4)
    np.testing.assert_allclose(a.rows, b.rows, atol=1e-15)
    np.testing.assert_array_equal(a.clearances.means, b.clearances.means)
