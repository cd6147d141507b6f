"""The clearance model: defaults, TOML, and the screw sampling of Eq. 2-3."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pinclear.clearance import ClearanceSpec, JointClearance, parse_clearance_toml
from pinclear.errors import ClearanceSpecError, UnknownJointError


def test_defaults_are_the_papers():
    jc = JointClearance()
    assert jc.beta_xy == pytest.approx(math.radians(0.1))
    assert jc.beta_z == pytest.approx(math.radians(0.05))
    assert jc.gamma == pytest.approx(math.pi)
    assert jc.b_xy == jc.b_z == 5e-5
    assert jc.cov == pytest.approx(1 / 3)
    assert JointClearance(active=False).beta_z == 0.0


def test_passive_joint_with_axial_clearance_is_rejected():
    with pytest.raises(ClearanceSpecError, match="passive"):
        JointClearance(active=False, beta_z=0.01)


@pytest.mark.parametrize("kw", [{"beta_xy": -1e-3}, {"cov": -0.1}, {"b_z": float("nan")}, {"b_xy": "big"}])
def test_bad_values_are_rejected(kw):
    with pytest.raises(ClearanceSpecError):
        JointClearance(**kw)


def test_screws_follow_eq2_with_the_parameters_of_eq3():
    res = ClearanceSpec().resolve(["a", "b"])
    rng = np.random.default_rng(0)
    u = rng.standard_normal((4, res.dim))
    screws = res.screws(u)
    for k in range(4):
        for j in range(2):
            bz, bxy, g, sxy, sz = res.means[j] * (1 + res.cov[j] * u[k, 5 * j : 5 * j + 5])
            expect = [bxy * math.cos(g), bxy * math.sin(g), bz, sxy * math.cos(g), sxy * math.sin(g), sz]
            np.testing.assert_allclose(screws[k, j], expect, rtol=1e-14, atol=1e-20)


def test_sampled_parameters_have_the_stated_mean_and_spread():
    res = ClearanceSpec().resolve(["a"])
    params = res.parameters(res.sample_normals(200_000, np.random.default_rng(1)))[:, 0, :]
    mean, sd = res.means[0], res.means[0] * res.cov[0]
    se = sd / math.sqrt(len(params))
    assert np.all(np.abs(params.mean(0) - mean) < 5 * se + 1e-30)
    # the standard error of a Gaussian sample standard deviation is sd / sqrt(2 n)
    np.testing.assert_allclose(params.std(0), sd, rtol=4.5 / math.sqrt(2 * len(params)))


def test_passive_joints_resolve_without_axial_rotation():
    res = ClearanceSpec().resolve(["a", "p"], active=[True, False])
    assert res.means[0, 0] > 0 and res.means[1, 0] == 0.0
    assert res.active == (True, False)


def test_toml_overrides_and_degrees():
    spec = parse_clearance_toml(
        """
        sigma_q = 1e-4
        [default]
        beta_xy_deg = 0.2
        cov = 0.25
        [joints.joint2]
        b_xy = 1e-4
        passive = true
        """
    )
    assert spec.default.beta_xy == pytest.approx(math.radians(0.2))
    assert spec.joints["joint2"].b_xy == 1e-4
    # overrides are merged onto [default] and a passive joint loses its axial clearance
    assert spec.joints["joint2"].cov == 0.25 and spec.joints["joint2"].beta_z == 0.0
    assert spec.sigma_q == 1e-4
    res = spec.resolve(["joint1", "joint2"])
    assert res.means[1, 3] == 1e-4


@pytest.mark.parametrize(
    "text, match",
    [
        ("[default\nb_xy = 1", "not valid TOML"),
        ("[default]\nbeta_xy = 0.1", "_deg"),
        ("[default]\nb_xy = 'x'", "must be a number"),
        ("color = 1", "unknown top-level key"),
        ("[joints.j]\nb_z = -1.0", r"joints\.j"),
    ],
)
def test_malformed_toml_is_a_clear_error(text, match):
    with pytest.raises(ClearanceSpecError, match=match):
        parse_clearance_toml(text)


def test_override_of_unknown_joint_lists_valid_joints():
    spec = ClearanceSpec(joints={"elbow": JointClearance()})
    with pytest.raises(UnknownJointError, match="joint1"):
        spec.resolve(["joint1", "joint2"])


def test_with_cov_changes_every_joint():
    spec = ClearanceSpec(joints={"a": JointClearance(cov=0.1)}).with_cov(0.2)
    assert spec.default.cov == 0.2 and spec.joints["a"].cov == 0.2


def test_override_on_a_passive_joint_keeps_the_joint_passive():
    """An override that does not state the role follows the mechanism: no axial clearance."""
    spec = parse_clearance_toml("[joints.p]\nb_xy = 7e-5\n")
    res = spec.resolve(["a", "p"], active=[True, False])
    assert res.active == (True, False)
    assert res.means[1, 0] == 0.0 and res.means[1, 3] == 7e-5
    # stating the role explicitly wins over the mechanism
    explicit = parse_clearance_toml("[joints.p]\nactive = true\n").resolve(["p"], active=[False])
    assert explicit.active == (True,) and explicit.means[0, 0] == pytest.approx(math.radians(0.05))
    # a [default] axial clearance is the active joints' value; passive joints still get 0
    custom = parse_clearance_toml("[default]\nbeta_z_deg = 0.2\n").resolve(["a", "p"], [True, False])
    assert custom.means[0, 0] == pytest.approx(math.radians(0.2)) and custom.means[1, 0] == 0.0
