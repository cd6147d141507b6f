"""ISO 9283 metrics and fleet simulation (CONVENTIONS 9) against hand computations."""

from __future__ import annotations

import math
import statistics
from dataclasses import replace

import numpy as np
import pytest

import pinclear
from pinclear.clearance import ClearanceSpec, JointClearance
from pinclear.errors import BadRegionError, InvalidParameterError, PinclearError
from pinclear.iso9283 import (
    ROBOTS_PER_BLOCK,
    commanded_poses,
    iso9283,
    iso_cube_points,
    pose_metrics,
    scale_spec,
    simulate_fleet,
    vap,
)
from pinclear.iso9283.simulate import merge_blocks
from pinclear.loads import ExternalWrench, LoadedMechanism, LoadSpec

Q_UR5 = [0.3, -1.0, 1.2, -0.5, 0.8, 0.2]
Q_UR5_B = [-0.4, -1.3, 1.6, -1.0, -0.7, 0.5]
ZERO = JointClearance(beta_xy=0.0, beta_z=0.0, b_xy=0.0, b_z=0.0, cov=0.0)
#: A generic external wrench at the tool: every component of every UR5 joint's load non-zero.
GENERIC = LoadSpec(
    link_inertias="none",
    wrench=ExternalWrench("tool0", force=(3.0, -4.0, -10.0), moment=(0.5, 0.7, -0.3), reference="world"),
)


@pytest.fixture(scope="module")
def ur5():
    return pinclear.load_mechanism("ur5")


def _poses(mech, *qs):
    return commanded_poses(mech, qs=list(qs) or [Q_UR5])


# ---------------------------------------------------------------- metric definitions
def test_metrics_match_a_hand_computation_with_the_sample_std():
    x = np.array([[1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 3.0], [1.0, 1.0, 1.0], [0.5, -1.0, 2.0]])
    x_c = np.array([0.1, 0.2, -0.3])
    bar = [sum(p[k] for p in x) / len(x) for k in range(3)]
    ap_hand = math.dist(bar, x_c)
    l = [math.dist(p, bar) for p in x]
    rp_hand = statistics.mean(l) + 3.0 * statistics.stdev(l)  # stdev: n - 1
    ap, rp, b = pose_metrics(x, x_c)
    assert ap == pytest.approx(ap_hand, rel=1e-14)
    assert rp == pytest.approx(rp_hand, rel=1e-14)
    assert b == pytest.approx(bar, rel=1e-14)
    # batched over leading axes, each slice its own test
    both = pose_metrics(np.stack([x, 2.0 * x]), np.stack([x_c, 2.0 * x_c]))
    assert both[1] == pytest.approx([rp_hand, 2.0 * rp_hand], rel=1e-14)


def test_vap_is_the_largest_distance_between_barycentres():
    b = np.array([[0.0, 0.0, 0.0], [3.0, 4.0, 0.0], [1.0, 0.0, 0.0]])
    assert vap(b) == pytest.approx(5.0)
    assert vap(b[:1]) == 0.0


def test_rp_needs_two_cycles():
    with pytest.raises(InvalidParameterError, match="cycles=1"):
        pose_metrics(np.zeros((1, 3)), np.zeros(3))


def test_iso_cube_points_sit_on_the_diagonals_at_ten_percent_from_the_corners():
    pts = iso_cube_points([0.4, 0.0, 0.2], 0.2)
    assert pts[0] == pytest.approx([0.4, 0.0, 0.2])
    diag = 0.2 * math.sqrt(3.0)
    for p in pts[1:]:
        d = p - pts[0]
        corner = pts[0] + 0.1 * np.sign(d)
        assert np.linalg.norm(p - corner) == pytest.approx(0.1 * diag)
        assert abs(d[0]) == pytest.approx(abs(d[1]))  # the diagonal plane x = y


# ---------------------------------------------------------------- fleet simulation
@pytest.mark.parametrize("contact", ["random", "loaded"])
@pytest.mark.parametrize("model", ["linear", "nonlinear"])
def test_zero_clearances_give_zero_ap_and_rp(ur5, contact, model):
    mech = replace(ur5, clearance=ClearanceSpec(default=ZERO))
    r = simulate_fleet(mech, _poses(mech), contact=contact, fleet=3, cycles=4, model=model)
    assert np.all(r.ap <= 1e-15) and np.all(r.rp <= 1e-15) and np.all(r.vap <= 1e-15)


def _loaded_screws_by_hand(w: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Screws of fully loaded joints (CONVENTIONS 9) from wrenches ``(n, 6)`` and sizes ``(n, 5)``."""
    g_m = np.arctan2(-w[:, 4], -w[:, 3])
    g_f = np.arctan2(-w[:, 1], -w[:, 0])
    return np.stack(
        [
            p[:, 1] * np.cos(g_m),
            p[:, 1] * np.sin(g_m),
            -np.sign(w[:, 5]) * p[:, 0],
            p[:, 3] * np.cos(g_f),
            p[:, 3] * np.sin(g_f),
            -np.sign(w[:, 2]) * p[:, 4],
        ],
        axis=1,
    )


def test_fully_loaded_joints_have_no_repeatability_and_ap_is_the_systematic_error(ur5):
    lm = LoadedMechanism(ur5, GENERIC)
    ls = lm.limit_state_at(np.array(Q_UR5))
    assert not ls.light, "every component must be above the threshold for this case"
    poses = _poses(ur5)
    r = simulate_fleet(ur5, poses, contact="loaded", load=GENERIC, fleet=60, cycles=6, seed=3)
    assert np.all(r.rp <= 1e-12 * r.ap)
    # robot k's sizes: the documented draw of block k // ROBOTS_PER_BLOCK
    res = ur5.chain.clearances
    w = lm.wrenches(np.array(Q_UR5))
    rows = ur5.limit_state_at(np.array(Q_UR5)).error_model.matrix[3:6]
    for k in (0, 7, 55):
        rng = np.random.default_rng(np.random.SeedSequence(entropy=3, spawn_key=(k // ROBOTS_PER_BLOCK,)))
        xi = rng.standard_normal((ROBOTS_PER_BLOCK, res.n_joints, 5))[k % ROBOTS_PER_BLOCK]
        sizes = res.means * (1.0 + res.cov[:, None] * xi)
        expected = np.linalg.norm(rows @ _loaded_screws_by_hand(w, sizes).ravel())
        assert r.ap[k, 0, 0] == pytest.approx(expected, rel=1e-12)
    # and at the clearance means (cov = 0) every robot has the same systematic error
    mech = replace(ur5, clearance=ClearanceSpec().with_cov(0.0))
    r0 = simulate_fleet(mech, poses, contact="loaded", load=GENERIC, fleet=4, cycles=3)
    expected = np.linalg.norm(rows @ _loaded_screws_by_hand(w, res.means).ravel())
    assert r0.ap == pytest.approx(np.full(r0.ap.shape, expected), rel=1e-12)
    assert np.all(r0.vap <= 1e-15)  # the approach does not matter: vAP = 0


def test_random_model_sizes_are_fixed_per_robot(ur5):
    # only the axial shift, which has no direction in the random model: no scatter
    spec = ClearanceSpec(default=replace(ZERO, b_z=5e-5, cov=1.0 / 3.0))
    mech = replace(ur5, clearance=spec)
    r = simulate_fleet(mech, _poses(mech), contact="random", fleet=20, cycles=5)
    assert np.all(r.rp <= 1e-12 * r.ap)
    assert np.std(r.ap[:, 0, 0]) > 0.05 * np.mean(r.ap[:, 0, 0])  # robots differ
    # negative control: the radial shift's angle is redrawn every cycle, so it scatters
    spec = ClearanceSpec(default=replace(ZERO, b_xy=5e-5, cov=1.0 / 3.0))
    r = simulate_fleet(replace(ur5, clearance=spec), _poses(ur5), contact="random", fleet=20, cycles=5)
    assert np.all(r.rp > 1e-6)


def test_vap_comes_from_the_approach_side_of_a_light_axial_rotation(ur5):
    bz = 1e-3
    spec = ClearanceSpec(
        default=ZERO, joints={"shoulder_pan_joint": replace(ZERO, beta_z=bz)}
    )  # only the base joint's axial rotation, at its mean
    mech = replace(ur5, clearance=spec)
    poses = _poses(mech)
    r = simulate_fleet(mech, poses, contact="loaded", fleet=2, cycles=3)  # gravity: no torque on joint 1
    assert "rotation" in r.light[0]["shoulder_pan_joint"]
    rho = math.hypot(*poses.points[0][:2])  # the tool's distance from the vertical base axis
    assert r.vap == pytest.approx(np.full((2, 1), 2.0 * bz * rho), rel=1e-12)
    assert np.all(r.rp <= 1e-15)
    # negative control: a torque about the base axis sets the side; both approaches agree
    twist = LoadSpec(wrench=ExternalWrench("tool0", force=(0.0, 20.0, 0.0), reference="world"))
    r = simulate_fleet(mech, poses, contact="loaded", load=twist, fleet=2, cycles=3)
    assert np.all(r.vap <= 1e-15)


def test_per_joint_breakdown_isolates_each_joint(ur5):
    spec = ClearanceSpec(default=ZERO, joints={"elbow_joint": JointClearance()})
    mech = replace(ur5, clearance=spec)
    r = simulate_fleet(mech, _poses(mech), contact="random", fleet=10, cycles=5)
    j = r.joint_names.index("elbow_joint")
    assert r.joint_ap[..., j] == pytest.approx(r.ap, rel=1e-12)
    assert r.joint_rp[..., j] == pytest.approx(r.rp, rel=1e-12)
    others = np.delete(r.joint_rp, j, axis=-1)
    assert np.all(others <= 1e-18)


def test_rp_and_ap_scale_linearly_with_a_uniform_clearance_factor(ur5):
    poses = _poses(ur5, Q_UR5, Q_UR5_B)
    for contact in ("random", "loaded"):
        one = simulate_fleet(ur5, poses, contact=contact, fleet=30, cycles=6, seed=5)
        k = 2.5
        scaled = simulate_fleet(ur5, poses, contact=contact, fleet=30, cycles=6, seed=5, scale=k)
        assert scaled.rp == pytest.approx(k * one.rp, rel=1e-11)
        assert scaled.ap == pytest.approx(k * one.ap, rel=1e-11)
        # the same through a scaled clearance spec
        spec_run = simulate_fleet(
            replace(ur5, clearance=scale_spec(None, k)), poses, contact=contact, fleet=30, cycles=6, seed=5
        )
        assert spec_run.rp == pytest.approx(scaled.rp, rel=1e-11)


def test_blocks_run_apart_merge_into_the_whole_fleet(ur5):
    poses = _poses(ur5)
    whole = simulate_fleet(ur5, poses, contact="loaded", fleet=2 * ROBOTS_PER_BLOCK + 5, cycles=4)
    parts = [
        simulate_fleet(ur5, poses, contact="loaded", fleet=2 * ROBOTS_PER_BLOCK + 5, cycles=4, blocks=b)
        for b in ([0, 2], [1])
    ]
    merged = merge_blocks(parts)
    assert merged.rp == pytest.approx(whole.rp, rel=1e-14)
    assert merged.vap == pytest.approx(whole.vap, rel=1e-14)


def test_nonlinear_agrees_with_linear_to_first_order(ur5):
    poses = _poses(ur5)
    lin = simulate_fleet(ur5, poses, contact="random", fleet=20, cycles=6)
    nl = simulate_fleet(ur5, poses, contact="random", fleet=20, cycles=6, model="nonlinear")
    # relative difference O(|de|) ~ 1e-3 rad
    assert np.max(np.abs(nl.rp - lin.rp) / lin.rp) < 2e-2
    assert nl.joint_ap is None


def test_report_has_both_models_and_si_keys(ur5):
    rep = iso9283(ur5, _poses(ur5, Q_UR5, Q_UR5_B), fleet=10, cycles=4)
    d = rep.to_dict()
    assert set(d["contacts"]) == {"random", "loaded"}
    s = d["contacts"]["loaded"]
    assert set(s["per_pose"]["q1"]) == {"ap_m", "rp_m", "vap_m"}
    assert set(s["worst_pose"]["rp_m"]) == {"median", "p95", "mean"}
    worst = np.median(rep.results["loaded"].rp[:, :, 0].max(axis=1))
    assert s["worst_pose"]["rp_m"]["median"] == pytest.approx(worst)
    assert "accuracy made by" in rep.text() and "[mm]" in rep.text()


# ---------------------------------------------------------------- bad inputs
@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"cycles": 1}, "cycles=1"),
        ({"fleet": 0}, "fleet=0"),
        ({"seed": -1}, "seed=-1"),
        ({"scale": -2.0}, "scale"),
    ],
)
def test_bad_run_values_are_named(ur5, kwargs, needle):
    with pytest.raises(InvalidParameterError, match=needle):
        simulate_fleet(ur5, _poses(ur5), **kwargs)


def test_unreachable_cube_is_refused_naming_it(ur5):
    with pytest.raises(BadRegionError, match=r"not reachable.*P1=\(5"):
        commanded_poses(ur5, cube_centre=[5.0, 0.0, 0.0], cube_size=0.2)
    with pytest.raises(PinclearError, match="cube size"):
        commanded_poses(ur5, cube_centre=[0.4, 0.0, 0.1], cube_size=-0.1)


def test_contact_and_approaches_are_checked(ur5):
    with pytest.raises(InvalidParameterError, match="contact='stuck'"):
        simulate_fleet(ur5, _poses(ur5), contact="stuck")
    with pytest.raises(InvalidParameterError, match="approaches have shape"):
        simulate_fleet(ur5, _poses(ur5), approaches=[[1.0, 1.0]])


def test_a_fleet_on_an_executor_gives_the_in_process_numbers(ur5):
    from concurrent.futures import ThreadPoolExecutor

    from pinclear.execution import Execution
    from pinclear.iso9283 import simulate_fleet_on

    poses = _poses(ur5)
    fleet = 2 * ROBOTS_PER_BLOCK + 3
    whole = simulate_fleet(ur5, poses, contact="loaded", fleet=fleet, cycles=4, seed=2)
    with ThreadPoolExecutor(2) as pool:
        spread = simulate_fleet_on(
            ur5,
            poses,
            execution=Execution(executor=pool),
            contact="loaded",
            fleet=fleet,
            cycles=4,
            seed=2,
            n_chunks=2,
        )
    assert spread.rp == pytest.approx(whole.rp, rel=1e-14)
    assert spread.joint_ap == pytest.approx(whole.joint_ap, rel=1e-14)
    assert spread.cloud == pytest.approx(whole.cloud, rel=1e-14)


def test_light_loaded_components_are_redrawn_every_cycle(ur5):
    # only the base joint's radial shift: gravity is along its axis, so it is light
    jc = replace(ZERO, b_xy=5e-5, cov=1.0 / 3.0)  # cov > 0: the random angle moves
    spec = ClearanceSpec(default=ZERO, joints={"shoulder_pan_joint": jc})
    mech = replace(ur5, clearance=spec)
    r = simulate_fleet(mech, _poses(mech), contact="loaded", fleet=10, cycles=8)
    assert "shift" in r.light[0]["shoulder_pan_joint"]
    assert np.all(r.rp > 1e-6)  # a random angle every cycle: scatter
    # negative control: a horizontal force on the tool loads that shift: no scatter
    push = LoadSpec(wrench=ExternalWrench("tool0", force=(0.0, 20.0, 0.0), reference="world"))
    r = simulate_fleet(mech, _poses(mech), contact="loaded", load=push, fleet=10, cycles=8)
    assert "shoulder_pan_joint" not in r.light[0] or "shift" not in r.light[0]["shoulder_pan_joint"]
    assert np.all(r.rp <= 1e-15)


@pytest.mark.parametrize("contact", ["random", "loaded"])
def test_cycles_match_the_library_limit_state_on_the_documented_draws(ur5, contact):
    """Robot 0's positions rebuilt from the limit states' own error maps (``errors(u)``)."""
    cycles, seed = 5, 4
    poses = _poses(ur5, Q_UR5, Q_UR5_B)
    r = simulate_fleet(ur5, poses, contact=contact, fleet=3, cycles=cycles, seed=seed)
    res = ur5.chain.clearances
    n = res.n_joints
    rng = np.random.default_rng(np.random.SeedSequence(entropy=seed, spawn_key=(0,)))
    sizes = rng.standard_normal((ROBOTS_PER_BLOCK, n, 5))[0]
    for p, q in enumerate(poses.qs):
        for d, signs in enumerate(r.approaches):
            ang = rng.standard_normal((ROBOTS_PER_BLOCK, cycles, n))[0]
            sgn = rng.standard_normal((ROBOTS_PER_BLOCK, cycles, n, 2))[0]
            if contact == "random":
                ls = ur5.limit_state_at(q)
                extra = np.zeros((cycles, 0))
            else:
                ls = LoadedMechanism(ur5, LoadSpec(), approach=tuple(signs)).limit_state_at(q)
                comp = ls.contact.sign_components
                extra = sgn[:, comp[:, 0], comp[:, 1]]
            xi = np.repeat(sizes[None], cycles, axis=0)
            xi[:, :, 2] = ang
            u = np.hstack([xi.reshape(cycles, 5 * n), extra])
            disp = ls.error_model.errors(u)[:, 3:6] if contact == "random" else ls.errors(u)
            x = poses.points[p] + disp
            assert r.cloud[p, d] == pytest.approx(x, rel=1e-12, abs=1e-15)
            ap, rp, _ = pose_metrics(x, poses.points[p])
            assert r.ap[0, p, d] == pytest.approx(ap, rel=1e-9)
            assert r.rp[0, p, d] == pytest.approx(rp, rel=1e-9)
