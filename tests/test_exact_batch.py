"""The exact method on many poses at once (pinclear.reliability.exact.batch) and its GRI dispatch.

Truths: per-pose exact estimates (independent points, importance mixture) and batched
plain Monte Carlo (indicator counts); tolerances from the combined standard errors.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import pinclear
from pinclear.errors import ReliabilityError
from pinclear.mechanisms.robots import load_robot
from pinclear.mechanisms.serial import clearance_limit_state
from pinclear.reliability.batch import batch_failure_counts
from pinclear.reliability.exact import conditional_exact
from pinclear.reliability.exact.batch import batch_conditional_exact
from pinclear.workspace import Box
from pinclear.workspace.indices import workspace_gri

BOX = Box(lower=(0.35, -0.15, 0.35), upper=(0.55, 0.15, 0.6), n=(3, 3, 3))


@pytest.fixture(scope="module")
def panda_states():
    mech = pinclear.load_mechanism("panda", e_max=3e-3)
    quad = BOX.quadrature()
    qs = mech.configurations(quad.points).configurations
    return mech, [mech.limit_state_at(q) for q in qs], quad.weights


def test_batched_exact_matches_per_pose_exact(panda_states):
    _, states, _ = panda_states
    sub = states[::4]  # 7 poses
    b = batch_conditional_exact(sub, target_cov=0.03, seed=1)
    assert b.fallback.size == 0 and np.all(b.trusted)
    assert np.all(b.std_error <= 0.03 * b.p_f)
    for i, ls in enumerate(sub):
        ref = conditional_exact(ls, target_cov=0.01, seed=100 + i)
        z = (b.p_f[i] - ref.p_f) / np.hypot(b.std_error[i], ref.std_error)
        assert abs(z) < 4.0, (i, b.p_f[i], ref.p_f)


def test_batched_exact_gri_agrees_with_batched_mc(panda_states):
    mech, states, w = panda_states
    ex = workspace_gri(mech, BOX, method="exact", seed=2, with_gci=False)
    assert ex.sampling_error_kind == "replicates"
    mc = batch_failure_counts(states, n_samples=400_000, seed=3)
    wn = w / w.sum()
    g_mc, se_mc = mc.weighted_mean(wn)
    assert abs(ex.gri - g_mc) < 4.0 * np.hypot(ex.sampling_std_error, se_mc)
    ok = mc.failures >= 50  # where MC resolves p_f
    assert ok.sum() >= 20
    z = (ex.p_f - mc.p_f)[ok] / np.hypot(ex.p_f_std_error, mc.std_error)[ok]
    assert np.max(np.abs(z)) < 4.0
    assert np.mean(z**2) < 2.0  # error bars neither too small nor wildly off


def test_rare_poses_fall_back_to_the_per_pose_mixture():
    robot = load_robot("paper_3r")
    ls = clearance_limit_state(robot.model, robot.data, np.array([0.3, -1.0, -1.2]), "ee")
    easy, rare = replace(ls, e_max=0.8e-3), replace(ls, e_max=1.7884e-3)  # p_f ~0.1, ~1e-6
    b = batch_conditional_exact([easy, rare], target_cov=0.05, max_samples=4096, seed=5)
    assert b.fallback.tolist() == [1]
    ref = conditional_exact(rare, target_cov=0.05, seed=5)
    assert b.p_f[1] == ref.p_f and b.std_error[1] == ref.std_error
    assert 3e-7 < b.p_f[1] < 3e-6
    value, se = b.weighted_mean(np.array([0.5, 0.5]))
    assert value == pytest.approx(0.5 * b.p_f.sum())
    assert se >= 0.5 * b.std_error[1]


def test_mixed_clearance_models_are_refused():
    robot = load_robot("paper_3r")
    ls = clearance_limit_state(robot.model, robot.data, np.array([0.3, -1.0, -1.2]), "ee")
    ur5 = load_robot("ur5")
    other = clearance_limit_state(ur5.model, ur5.data, np.zeros(6), "tool0")
    with pytest.raises(ReliabilityError, match="clearance model"):
        batch_conditional_exact([ls, other])


def test_gri_dispatch_keeps_the_per_pose_path_with_n_samples(panda_states):
    mech, _, _ = panda_states
    small = Box(lower=(0.4, -0.05, 0.4), upper=(0.5, 0.05, 0.5), n=(2, 1, 1))
    per_pose = workspace_gri(mech, small, method="exact", n_samples=512, seed=0, with_gci=False)
    assert per_pose.sampling_error_kind == "correlated-bound"
    off = workspace_gri(mech, small, method="exact", batched=False, seed=0, with_gci=False)
    assert off.sampling_error_kind == "correlated-bound"
