"""The limit state: exact gradients and Hessians against finite differences, and the
conditional-Gaussian structure against sample moments."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_q

from pinclear.clearance import ClearanceSpec
from pinclear.errors import InvalidParameterError
from pinclear.limit_state import ClearanceLimitState, LinearErrorModel
from pinclear.mechanisms.serial import clearance_limit_state


@pytest.fixture(params=["translation", "rotation"])
def limit_states(request, arms):
    rng = np.random.default_rng(7)
    out = []
    for robot, frame in arms:
        q = random_q(robot.model, rng)
        out.append(clearance_limit_state(robot.model, robot.data, q, frame, component=request.param))
    return out


def test_gradient_matches_central_differences(limit_states):
    rng = np.random.default_rng(0)
    h = 1e-6
    for ls in limit_states:
        u = rng.standard_normal(ls.dim)
        fd = np.array(
            [
                (ls.value((u + h * e)[None])[0] - ls.value((u - h * e)[None])[0]) / (2 * h)
                for e in np.eye(ls.dim)
            ]
        )
        g = ls.gradient(u)
        np.testing.assert_allclose(g, fd, atol=1e-7 * np.abs(g).max())


def test_hessian_matches_differences_of_the_gradient(limit_states):
    rng = np.random.default_rng(1)
    h = 1e-6
    for ls in limit_states:
        u = rng.standard_normal(ls.dim)
        fd = np.array([(ls.gradient(u + h * e) - ls.gradient(u - h * e)) / (2 * h) for e in np.eye(ls.dim)])
        hess = ls.hessian(u)
        np.testing.assert_allclose(hess, hess.T, atol=1e-14)
        np.testing.assert_allclose(hess, fd, atol=1e-6 * np.abs(hess).max())


def test_conditional_gaussian_matches_sample_moments(robot_3r):
    ls = clearance_limit_state(robot_3r.model, robot_3r.data, [0.3, -1.0, -1.2], "ee")
    rng = np.random.default_rng(2)
    angles = rng.standard_normal(3)
    mean, cov = ls.conditional_gaussian(angles[None])
    n = 400_000
    u = rng.standard_normal((n, ls.dim))
    u[:, ls.angle_indices] = angles
    err = ls.errors(u)
    sd = np.sqrt(np.diag(cov[0]))
    assert np.all(np.abs(err.mean(0) - mean[0]) < 5 * sd / np.sqrt(n))
    # standard error of a sample covariance entry: sqrt((S_aa S_bb + S_ab^2) / n)
    c = cov[0]
    se = np.sqrt((np.outer(np.diag(c), np.diag(c)) + c**2) / n)
    assert np.all(np.abs(np.cov(err.T) - c) < 4.5 * se)


def test_actuator_errors_enter_linearly():
    spec = ClearanceSpec(sigma_q=1e-4)
    res = spec.resolve(["a"], actuated_names=["a"])
    matrix = np.zeros((6, 6))
    matrix[3:, 3:] = np.eye(3)
    act = np.zeros((6, 1))
    act[3, 0] = 2.0
    ls = ClearanceLimitState(LinearErrorModel(matrix, res, act), e_max=1e-3)
    u = np.zeros((1, ls.dim))
    u[0, -1] = 1.5
    base = ls.errors(np.zeros((1, ls.dim)))[0]
    np.testing.assert_allclose(ls.errors(u)[0] - base, [2.0 * 1.5e-4, 0, 0], atol=1e-18)
    _, cov = ls.conditional_gaussian(np.zeros((1, 1)))
    assert cov[0, 0, 0] >= (2.0 * 1e-4) ** 2


def test_invalid_limit_states_are_rejected(robot_3r):
    res = ClearanceSpec().resolve(["a"])
    with pytest.raises(InvalidParameterError, match=r"expected \(6, 6\)"):
        LinearErrorModel(np.zeros((6, 12)), res)
    good = LinearErrorModel(np.zeros((6, 6)), res)
    with pytest.raises(InvalidParameterError, match="e_max"):
        ClearanceLimitState(good, e_max=0.0)
    with pytest.raises(InvalidParameterError, match="component"):
        ClearanceLimitState(good, component="both")
