"""Closed chains: loop closure, Jacobians, both propagation rules, bad input."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from pinclear.clearance import ClearanceSpec
from pinclear.errors import ClosedChainError, ReliabilityError, UnknownJointError
from pinclear.mechanisms import is_closed_chain, load_mechanism
from pinclear.mechanisms.closed import (
    ClosedChain,
    Closure,
    assemble,
    closed_positioning_jacobian,
    closure_error_model,
    closure_jacobian,
    ee_position,
    exact_closed_error,
    from_pinocchio,
    inverse_kinematics,
    load_closed_chain,
    paper_rule_limit_state,
    pinocchio_residuals,
)
from pinclear.mechanisms.serial.propagation import error_map
from pinclear.paper.mechanisms import paper_5r, paper_5r_ik, paper_cpm, write_paper_files
from pinclear.reliability.mc import monte_carlo

ROOT = Path(__file__).resolve().parents[1]


def closed_pose_limit_state(name, values, **kw):
    """``(limit_state, info)`` of a closed chain at ``values``, through the public API."""
    mech = load_mechanism(name, **kw)
    pose = mech.pose(values)
    return mech.limit_state_at(pose.q), pose.info


@pytest.fixture(scope="module", params=["5r", "cpm"])
def mech(request):
    return paper_5r() if request.param == "5r" else paper_cpm()


def test_linearised_closure_matches_exact_reassembly_to_first_order(mech):
    data = mech.data()
    q = mech.q_reference
    cem = closure_error_model(mech, data, q, ClearanceSpec(sigma_q=1e-4))
    res = cem.error_model.clearances
    rng = np.random.default_rng(3)
    for _ in range(3):
        u = rng.standard_normal(res.dim)
        de, dqa = res.screws(u[None])[0], res.actuator_errors(u[None])[0]
        rel = []
        for s in (1.0, 0.1):
            lin = cem.error_model.matrix @ (s * de).ravel() + cem.error_model.actuator_matrix @ (s * dqa)
            ex = exact_closed_error(mech, q, s * de, s * dqa)
            rel.append(np.linalg.norm(lin - ex) / np.linalg.norm(ex))
        assert rel[0] < 0.05
        assert 5.0 < rel[0] / rel[1] < 20.0  # relative difference O(|de|)


def test_positioning_jacobian_matches_finite_differences(mech):
    data = mech.data()
    asm = assemble(mech, mech.q_reference[mech.active_q], data=data)
    jac, _ = closed_positioning_jacobian(mech, data, asm.q)
    h = 1e-6
    fd = np.zeros_like(jac)
    for k in range(len(mech.active)):
        qa = asm.q_active.copy()
        qa[k] += h
        up = ee_position(mech, data, assemble(mech, qa, q0=asm.q).q)[list(mech.task)]
        qa[k] -= 2 * h
        dn = ee_position(mech, data, assemble(mech, qa, q0=asm.q).q)[list(mech.task)]
        fd[:, k] = (up - dn) / (2 * h)
    np.testing.assert_allclose(jac, fd, atol=1e-7 * max(1.0, np.abs(fd).max()))


def test_cpm_jacobian_is_identity_and_gci_is_one():
    mech = paper_cpm()
    data = mech.data()
    rng = np.random.default_rng(0)
    for _ in range(5):
        p = mech.q_reference[mech.active_q] + rng.uniform(-0.01, 0.01, 3)
        asm = inverse_kinematics(mech, p, data=data)
        np.testing.assert_allclose(ee_position(mech, data, asm.q), p, atol=1e-12)
        jac, _ = closed_positioning_jacobian(mech, data, asm.q)
        np.testing.assert_allclose(jac, np.eye(3), atol=1e-10)
        assert 1.0 / np.linalg.cond(jac) == pytest.approx(1.0, abs=1e-9)


def test_pinocchio_constraint_models_agree(mech):
    data = mech.data()
    q = mech.q_reference
    for r in pinocchio_residuals(mech, data, q):
        assert np.abs(r).max() < 1e-12
    ours = closure_jacobian(mech, data, q)
    row = 0
    for cm, c in zip(mech.constraint_models(), mech.closures, strict=True):
        cd = cm.createData()
        pin.forwardKinematics(mech.model, data, q)
        pin.computeJointJacobians(mech.model, data, q)
        cm.calc(mech.model, data, cd)
        theirs = cm.jacobian(mech.model, data, cd)  # rows in the c1 frame
        rot = cd.oMc1.rotation
        blk = ours[row : row + len(c.rows)]
        row += len(c.rows)
        mine = np.vstack([rot.T @ blk[:3]] + ([rot.T @ blk[3:]] if c.kind == "frame" else []))
        np.testing.assert_allclose(mine, theirs, atol=1e-10)


def test_numerical_ik_matches_closed_form_5r():
    mech = paper_5r()
    for point in ((0.0, 0.16), (0.03, 0.15), (-0.04, 0.17)):
        asm = inverse_kinematics(mech, point)
        ref = paper_5r_ik(point, 0.12, 0.10, 0.08)
        diff = (asm.q - ref + np.pi) % (2 * np.pi) - np.pi
        np.testing.assert_allclose(diff, 0.0, atol=1e-9)


def test_paper_rule_chain_map_is_the_serial_error_map():
    mech = paper_5r()
    data = mech.data()
    ls = paper_rule_limit_state(mech, data, mech.q_reference)
    # chain 2 (A2, B2, pin) ends at the end effector: its map is the serial one
    serial = error_map(mech.model, mech.model.createData(), mech.q_reference, "chain2_P")
    np.testing.assert_allclose(ls.chain_maps[1][:, 12:], serial, atol=1e-12)
    assert np.abs(ls.chain_maps[1][:, :12]).max() == 0.0


def test_paper_rule_runs_with_mc_and_form_refuses_it():
    ls, info = closed_pose_limit_state("paper_5r", {"point": [0.0, 0.16]}, rule="paper", e_max=1e-4)
    res = monte_carlo(ls, n_samples=20000, seed=1)
    assert 0.0 <= res.p_f <= 1.0
    # Eq. 13 keeps the smallest component: never larger than any chain's error
    u = np.random.default_rng(0).standard_normal((500, ls.dim))
    per = ls.chain_errors(u)[..., 3:]
    assert np.all(np.abs(ls.errors(u)) <= np.abs(per).min(axis=1) + 1e-18)
    from pinclear.reliability import get_method

    with pytest.raises(ReliabilityError):
        get_method("form")(ls)


def test_near_type2_singularity_pf_goes_to_one_without_nan():
    mech = paper_5r()
    data = mech.data()
    # walk down the symmetry axis to the type II locus (distal links aligned)
    ys = np.linspace(0.16, 0.11, 201)
    q0 = None
    best = (np.inf, None)
    for y in ys:
        asm = inverse_kinematics(mech, [0.0, y], data=data, q0=q0)
        q0 = asm.q
        _, ratio = closed_positioning_jacobian(mech, data, asm.q)
        if ratio < best[0]:
            best = (ratio, asm.q_active)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        ls, info = closed_pose_limit_state("paper_5r", best[1])
    assert info["near_singular"]
    assert np.all(np.isfinite(ls.error_model.matrix))
    res = monte_carlo(ls, n_samples=20000, seed=2)
    assert res.p_f > 0.9
    far, info_far = closed_pose_limit_state("paper_5r", {"point": [0.0, 0.18]})
    assert not info_far["near_singular"]
    assert monte_carlo(far, n_samples=20000, seed=2).p_f < 0.01


def test_unassemblable_configuration_says_how_far():
    mech = paper_5r()
    with pytest.raises(ClosedChainError, match=r"open by [0-9.e-]+ m"):
        assemble(mech, [0.0, np.pi])  # arms pointing apart: the loop cannot close
    with pytest.raises(ClosedChainError, match="out of reach"):
        inverse_kinematics(mech, [0.0, 0.5])


def test_closure_between_missing_frames_is_refused():
    mech = paper_5r()
    with pytest.raises(ClosedChainError, match='"nope".*valid frames'):
        from_pinocchio(mech.model, closures=[("chain1_P", "nope")], active=mech.active, ee_frame="chain2_P")


def test_sidecar_naming_unknown_joint_is_refused(tmp_path):
    write_paper_files(tmp_path)
    side = tmp_path / "paper_5r.mechanism.toml"
    side.write_text(
        side.read_text().replace('"chain1_active", "chain2_active"', '"chain1_active", "chain9_active"')
    )
    with pytest.raises(UnknownJointError, match="chain9_active"):
        load_closed_chain(tmp_path / "paper_5r.urdf")
    (tmp_path / "paper_cpm.mechanism.toml").unlink()
    assert not is_closed_chain(tmp_path / "paper_cpm.urdf")
    with pytest.raises(ClosedChainError, match="no mechanism sidecar"):
        load_closed_chain(tmp_path / "paper_cpm.urdf")


def test_generated_files_match_the_repository(tmp_path):
    write_paper_files(tmp_path)
    for name in ("paper_5r.urdf", "paper_5r.mechanism.toml", "paper_cpm.urdf", "paper_cpm.mechanism.toml"):
        assert (tmp_path / name).read_text() == (ROOT / "urdf" / name).read_text(), name
    m = load_closed_chain(ROOT / "urdf" / "paper_5r.urdf")
    assert isinstance(m, ClosedChain) and m.closures[0] == Closure("chain1_P", "chain2_P", "frame", "loop_P")
    np.testing.assert_allclose(m.q_reference, paper_5r().q_reference, atol=1e-9)
