"""Dexterity, GCI and GRI against closed forms and independent estimates."""

import math

import numpy as np
import pinocchio as pin
import pytest

from pinclear.errors import BadRegionError, ReliabilityError
from pinclear.mechanisms.serial import SerialMechanism
from pinclear.paper import paper_3r_torus
from pinclear.paper.models import paper_3r_urdf
from pinclear.reliability.mc import monte_carlo
from pinclear.workspace import JointBox, PointSet
from pinclear.workspace.indices import dexterity, gci, gri, local_dexterity, workspace_gri


@pytest.fixture(scope="module")
def mech():
    return SerialMechanism(pin.buildModelFromXML(paper_3r_urdf()), "ee", e_max=5e-4)


def test_local_dexterity_closed_form():
    assert local_dexterity(np.diag([2.0, 1.0, 0.5])) == pytest.approx(0.25)
    assert local_dexterity(np.zeros((3, 3))) == 0.0
    rot = np.linalg.qr(np.random.default_rng(0).standard_normal((3, 3)))[0]
    assert local_dexterity(rot @ np.diag([3.0, 2.0, 1.0])) == pytest.approx(1 / 3)


def test_dexterity_of_3r_is_rotation_invariant(mech):
    d = mech.data
    a = dexterity(mech.model, d, [0.0, -0.3, 0.4], "ee")
    b = dexterity(mech.model, d, [1.2, -0.3, 0.4], "ee")
    assert a == pytest.approx(b, rel=1e-12)
    # extended arm (theta3 = -90 deg) is singular
    assert dexterity(mech.model, d, [0.0, -0.3, -math.pi / 2], "ee") < 1e-8


def test_gri_of_constant_pf_equals_the_constant(mech):
    """p_f is invariant to joint 1: a region along theta1 only has constant p_f."""
    q = np.array([[t, -0.4, -0.9] for t in np.linspace(-1.5, 1.4, 9)])
    states = mech.limit_states(q)
    w = np.random.default_rng(1).random(9) + 0.1
    res = gri(states, w, n_samples=20_000, seed=3, dtype=np.float64)
    single = monte_carlo(states[0], n_samples=20_000, seed=3).p_f
    assert single > 0.01
    assert res.gri == pytest.approx(single, rel=1e-12)
    assert np.ptp(res.p_f) == 0.0


def test_gri_weighted_average_of_independent_estimates(mech):
    q = np.array([[0.0, -0.4, x] for x in (-0.9, -0.5, 0.0, 0.5)])
    states = mech.limit_states(q)
    w = np.array([1.0, 2.0, 3.0, 4.0])
    res = gri(states, w, n_samples=40_000, seed=5)
    ref = [monte_carlo(s, n_samples=40_000, seed=1000 + k) for k, s in enumerate(states)]
    expected = sum(wi * r.p_f for wi, r in zip(w, ref, strict=True)) / w.sum()
    se = math.sqrt(sum((wi / w.sum()) ** 2 * r.std_error**2 for wi, r in zip(w, ref, strict=True)))
    combined = math.hypot(se, res.sampling_std_error)
    assert abs(res.gri - expected) < 4.5 * combined


def test_generic_method_path_matches_batched(mech):
    q = np.array([[0.0, -0.4, x] for x in (-0.9, -0.3)])
    states = mech.limit_states(q)
    a = gri(states, [1, 1], method="mc", batched=False, n_samples=10_000, seed=2)
    b = gri(states, [1, 1], method="mc", n_samples=10_000, seed=2, dtype=np.float64)
    assert a.gri == pytest.approx(b.gri, rel=1e-12)
    assert a.sampling_error_kind == "correlated-bound" and b.sampling_error_kind == "batch-means"


def test_workspace_gri_torus_and_gci(mech):
    res = workspace_gri(mech, paper_3r_torus(0.15, 0.10, n=(2, 4, 6)), n_samples=5000)
    assert res.volume == pytest.approx(math.pi * 0.025**2 * 0.15 * math.pi)
    assert res.weight_sum == pytest.approx(res.volume, rel=1e-12)
    dex = [local_dexterity(mech.positioning_jacobian(q)) for q in res.configurations]
    assert res.gci == pytest.approx(gci(dex, res.weights))
    assert 0.0 <= res.gri <= 1.0 and res.quadrature_error is not None


def test_unreachable_points_are_reported(mech):
    pts = PointSet(np.array([[0.15, 0.01, -0.1], [0.0, 0.0, 1.0]]))
    with pytest.raises(BadRegionError, match="1 of 2 workspace points"):
        workspace_gri(mech, pts, n_samples=1000)
    res = workspace_gri(mech, pts, n_samples=1000, on_unreachable="skip")
    assert res.n_unreachable == 1 and res.n_points == 1
    assert "no IK solution" in res.warnings[0]


def test_bad_inputs(mech):
    s = mech.limit_state_at(np.zeros(3))
    with pytest.raises(BadRegionError):
        gri([], [])
    with pytest.raises(BadRegionError):
        gri([s, s], [0.0, 0.0])
    with pytest.raises(BadRegionError):
        gri([s, s], [1.0])
    with pytest.raises(ReliabilityError):
        gri([s], [1.0], method="nope")
    with pytest.raises(BadRegionError):
        workspace_gri(mech, JointBox(n=3, lower=[0, 0, 0], upper=[0, 1, 1]))
