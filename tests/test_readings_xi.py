"""Eq. 3 read with one ``xi`` per joint (``ClearanceSpec`` ``xi="per_joint"``).

Truths: a plain Monte Carlo of the definition written here from the reference
implementation (tests/reference_impl.py: its own D-H chain, linear map and screw
formula; one normal per joint repeated over the five parameters, its own bit
generator), central finite differences for the derivatives, and the spec's own
round trip through TOML and JSON.

Expected direction (derivation). With independent normals, inflating every magnitude
of a joint by ``1 + cov z`` costs ``|z| sqrt(k)`` in standard-normal distance (``k``
magnitudes the error sees, 3 or 4 per joint); with one shared normal it costs
``|z|``. The distance to the failure set (FORM's beta) shrinks, so where failure is
rare (beta large) p_f rises under ``per_joint``. It is not a statement about the
variance of ``e_T``: at the 3R pose ``q = 0`` its standard deviation *falls*
(1.55e-4 -> 1.16e-4 m: tilt and shift of one joint partly cancel at the tip when
they move together) while p_f rises 6x; the tests check the tail, where the
derivation applies.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from pinclear.clearance import ClearanceSpec, JointClearance, parse_clearance_toml
from pinclear.errors import ClearanceSpecError, ReliabilityError
from pinclear.mechanisms import load_mechanism
from pinclear.reliability import estimate

sys.path.insert(0, str(Path(__file__).parent))
import reference_impl as ref  # noqa: E402

PER_JOINT = ClearanceSpec().with_xi("per_joint")


def _ref_mc_shared(q, n_samples: int, seed: int, shared: bool) -> tuple[float, float]:
    """Plain MC of ``P(||dp_t|| > e_max)`` with the reference linear map."""
    chain = ref.paper_3r_chain()
    rows = ref.linear_map(chain, q)[3:6]
    means = ref.default_means(3)
    rng = np.random.Generator(np.random.SFC64(seed))
    fails = done = 0
    while done < n_samples:
        m = min(500_000, n_samples - done)
        z = rng.standard_normal((m, 3 if shared else 15))
        u = np.repeat(z, 5, axis=1) if shared else z
        de = ref.screws_from_normals(u, means, ref.COV).reshape(m, 18)
        fails += int(np.count_nonzero(np.linalg.norm(de @ rows.T, axis=1) > ref.E_MAX))
        done += m
    p = fails / n_samples
    return p, math.sqrt(p * (1.0 - p) / n_samples)


def _ls(q, spec):
    return load_mechanism("paper_3r", clearance=spec).limit_state_at(np.asarray(q, float))


def test_spec_option_validates_and_round_trips():
    assert ClearanceSpec().xi == "independent"
    assert PER_JOINT.xi == "per_joint"
    mixed = ClearanceSpec(joints={"joint2": JointClearance(xi="per_joint")})
    assert mixed.xi == "mixed"
    with pytest.raises(ClearanceSpecError, match=r"xi='shared'.*independent.*per_joint"):
        JointClearance(xi="shared")
    spec = parse_clearance_toml('[default]\nxi = "per_joint"\n[joints.joint3]\nxi = "independent"\n')
    assert spec.default.xi == "per_joint" and spec.joints["joint3"].xi == "independent"
    with pytest.raises(ClearanceSpecError, match=r"\[default\] xi=1"):
        parse_clearance_toml("[default]\nxi = 1\n")
    d = json.loads(json.dumps(PER_JOINT.to_dict()))
    assert d["xi"] == "per_joint" and d["default"]["xi"] == "per_joint"
    assert PER_JOINT != ClearanceSpec()


def test_standard_normal_space_has_one_normal_per_shared_joint():
    res = ClearanceSpec(sigma_q=1e-4, joints={"b": JointClearance(xi="per_joint")}).resolve(
        ["a", "b", "c"], actuated_names=["a"]
    )
    assert res.dim == 5 + 1 + 5 + 1 and res.xi == "mixed"
    assert res.angle_positions.tolist() == [2, 5, 8]
    u = np.arange(res.dim, dtype=float)[None] / 10.0
    xi5 = np.r_[u[0, :5], [u[0, 5]] * 5, u[0, 6:11]]
    expected = res.means * (1.0 + res.cov[:, None] * xi5.reshape(3, 5))
    np.testing.assert_allclose(res.parameters(u)[0], expected)
    np.testing.assert_allclose(res.actuator_errors(u), [[1.1e-4]])


def test_per_joint_raises_tail_pf_as_derived_and_methods_agree_with_reference_mc():
    q = np.zeros(3)
    n = 600_000
    p_ind, se_ind = _ref_mc_shared(q, n, seed=11, shared=False)
    p_sh, se_sh = _ref_mc_shared(q, n, seed=12, shared=True)
    # derived direction, by many standard errors (about 1.3e-3 against 2.2e-4)
    assert p_sh - p_ind > 8.0 * math.hypot(se_ind, se_sh)
    ls = _ls(q, PER_JOINT)
    assert ls.dim == 3
    mc = estimate(ls, "mc", n_samples=400_000, seed=3)
    assert abs(mc.p_f - p_sh) < 4.0 * math.hypot(mc.std_error, se_sh)
    is_ = estimate(ls, "is", seed=1)
    assert abs(is_.p_f - p_sh) < 4.0 * math.hypot(is_.std_error, se_sh)
    sorm = estimate(ls, "sorm")
    assert 0.7 * p_sh < sorm.p_f < 1.4 * p_sh  # SORM is an approximation: loose band
    for r in (mc, is_, sorm):
        assert r.clearance.xi == "per_joint"
        assert r.to_dict()["clearance"]["xi"] == "per_joint"
    json.dumps(mc.to_dict())


def test_exact_refuses_per_joint_and_names_the_reading():
    ls = _ls([0.3, -0.5, 0.4], PER_JOINT)
    with pytest.raises(ReliabilityError, match=r"exact.*xi='per_joint'.*'mc', 'is', 'form' or 'sorm'"):
        estimate(ls, "exact")
    assert not hasattr(ls, "conditional_gaussian")
    assert hasattr(_ls([0.3, -0.5, 0.4], ClearanceSpec()), "conditional_gaussian")


def test_per_joint_derivatives_match_finite_differences():
    ls = _ls([0.2, -0.4, 0.6], PER_JOINT)
    u0 = np.array([0.3, -0.7, 1.1])
    h = 1e-5
    eye = np.eye(3)
    fd_g = np.array([(ls.value(u0 + h * e) - ls.value(u0 - h * e))[0] / (2 * h) for e in eye])
    np.testing.assert_allclose(ls.gradient(u0), fd_g, rtol=1e-6, atol=1e-12)
    fd_h = np.array([(ls.gradient(u0 + h * e) - ls.gradient(u0 - h * e)) / (2 * h) for e in eye])
    np.testing.assert_allclose(ls.hessian(u0), fd_h, rtol=1e-5, atol=1e-10)


def test_per_joint_equals_independent_when_all_normals_agree():
    """Independent limit state at ``u5 = repeat(z, 5)`` is the shared one at ``z``."""
    q = [0.1, -0.3, 0.5]
    shared, indep = _ls(q, PER_JOINT), _ls(q, ClearanceSpec())
    z = np.random.default_rng(4).standard_normal((50, 3))
    np.testing.assert_allclose(shared.value(z), indep.value(np.repeat(z, 5, axis=1)), rtol=1e-12)


def test_closed_chain_per_joint_space_and_sampling_method():
    spec = ClearanceSpec(sigma_q=1e-4).with_xi("per_joint")
    mech = load_mechanism("paper_5r", clearance=spec, e_max=2e-4)
    ls = mech.limit_state_at(mech.pose().q)
    assert ls.dim == 5 + 2
    r = estimate(ls, "mc", n_samples=20_000, seed=0)
    assert 0.0 < r.p_f < 1.0 and r.clearance.xi == "per_joint"


def test_score_function_sensitivities_refuse_a_shared_xi():
    """The likelihood-ratio weights assume five independent normals per joint."""
    import pinclear
    from pinclear.errors import ReliabilityError
    from pinclear.reliability.sensitivity import mc_sensitivities

    spec = pinclear.ClearanceSpec().with_xi("per_joint")
    ls = pinclear.load_mechanism("paper_3r", clearance=spec).limit_state_at([0.3, -1.0, -1.2])
    with pytest.raises(ReliabilityError, match="per_joint"):
        mc_sensitivities(ls, n_samples=1000)


def test_an_allocated_spec_keeps_the_reading_of_xi():
    import numpy as np

    import pinclear
    from pinclear.decisions.allocate import allocated_spec

    spec = pinclear.ClearanceSpec().with_xi("per_joint")
    res = spec.resolve(["joint1", "joint2", "joint3"])
    out = allocated_spec(spec, res, np.ones(3), np.ones(3))
    assert out.xi == "per_joint"
    # same means: the allocated spec resolves to the arrays it was built from
    np.testing.assert_array_equal(out.resolve(["joint1", "joint2", "joint3"]).means, res.means)
