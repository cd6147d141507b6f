"""The paper's finite-difference FORM/SORM (``variant="paper-fd"``)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import norm

from pinclear.errors import InvalidParameterError
from pinclear.mechanisms.serial import clearance_limit_state
from pinclear.reliability import estimate
from pinclear.reliability.form import form
from pinclear.reliability.form.paper_fd import EPSILON, IOTA, FiniteDifferenceLimitState
from pinclear.reliability.sorm import sorm


class Paraboloid:
    """``g = beta - u_0 + 0.5 sum_j k_j u_j^2 + 0.02 u_0^3`` with closed-form derivatives."""

    def __init__(self, beta=2.5, k=(0.3, -0.2, 0.1)):
        self.beta, self.k = beta, np.asarray(k, float)
        self.dim, self.e_max, self.clearance = 1 + self.k.size, 1.0, None

    def value(self, u):
        u = np.atleast_2d(u)
        return self.beta - u[:, 0] + 0.5 * (u[:, 1:] ** 2 @ self.k) + 0.02 * u[:, 0] ** 3

    def gradient(self, u):
        return np.concatenate([[-1.0 + 0.06 * u[0] ** 2], self.k * u[1:]])

    def hessian(self, u):
        return np.diag(np.concatenate([[0.12 * u[0]], self.k]))


@pytest.fixture(scope="module")
def ls_3r(robot_3r):
    data = robot_3r.model.createData()
    return clearance_limit_state(robot_3r.model, data, np.radians([0.0, 0.0, -30.0]), "ee")


def _errors(ls, u, step):
    fd = FiniteDifferenceLimitState(ls, step=step)
    ge, he = ls.gradient(u), ls.hessian(u)
    eg = np.abs(fd.gradient(u) - ge).max() / np.abs(ge).max()
    eh = np.abs(fd.hessian(u) - he).max() / np.abs(he).max()
    return eg, eh


@pytest.mark.parametrize("which", ["paraboloid", "3r"])
def test_forward_differences_are_first_order_in_the_step(which, ls_3r):
    ls = Paraboloid() if which == "paraboloid" else ls_3r
    u = np.random.default_rng(3).standard_normal(ls.dim)
    eg1, eh1 = _errors(ls, u, IOTA)
    eg2, eh2 = _errors(ls, u, 10 * IOTA)
    # truncation error O(h): small at the paper's step, and ten times the step gives
    # about ten times the error (5x-20x; rounding is far below at these steps)
    assert eg1 < 50 * IOTA and eh1 < 50 * IOTA
    assert 5.0 < eg2 / eg1 < 20.0
    assert 5.0 < eh2 / eh1 < 20.0


def test_counts_the_value_rows_it_spends():
    ls = FiniteDifferenceLimitState(Paraboloid())
    ls.gradient(np.zeros(4))
    ls.hessian(np.zeros(4))
    assert ls.n_values == 5 + (1 + 4 + 10)


def test_paper_fd_is_recorded_and_close_to_exact_derivatives(ls_3r):
    single = form(ls_3r, variant="single", check=0)
    fd = form(ls_3r, variant="paper-fd", check=0)
    assert fd.extras["variant"] == "paper-fd"
    assert "finite differences" in fd.extras["derivatives"] and single.extras["derivatives"] == "exact"
    # the finite differences cost dim + 1 value rows per gradient
    assert fd.n_evaluations > single.n_evaluations + fd.extras["evaluations"]["gradients"] * ls_3r.dim
    # beta converged to the paper's tolerance epsilon: p_f within what that allows
    assert abs(fd.design_points[0].beta - single.design_points[0].beta) < 10 * EPSILON
    s_single = sorm(ls_3r, variant="single", check=0)
    s_fd = estimate(ls_3r, "sorm", variant="paper-fd", check=0)
    assert s_fd.extras["variant"] == "paper-fd"
    assert s_fd.p_f == pytest.approx(s_single.p_f, rel=0.02)


def test_paper_fd_on_a_paraboloid_matches_breitung_closed_form():
    ls = Paraboloid(k=(0.3, 0.2, 0.1))
    res = sorm(ls, variant="paper-fd", check=0)
    # at the design point u = (beta*, 0, 0) with g(beta*) = 0; curvature kappa_j = k_j / |g'|
    b = res.design_points[0].beta
    slope = 1.0 - 0.06 * b**2
    expect = norm.sf(b) * np.prod(1.0 + b * np.array([0.3, 0.2, 0.1]) / slope) ** -0.5
    assert res.p_f == pytest.approx(expect, rel=1e-3)


def test_paper_fd_refusals(ls_3r):
    points = form(ls_3r, variant="single", check=0).design_points
    with pytest.raises(InvalidParameterError, match="paper-fd"):
        form(ls_3r, variant="paper-fd", design_points=points)
    with pytest.raises(InvalidParameterError, match="paper-fd"):
        sorm(ls_3r, variant="paper-fd", design_points=points)
    with pytest.raises(InvalidParameterError, match="paper-fd"):
        form(ls_3r, variant="paper_fd")
    for bad in (0.0, -1e-4, float("nan"), [1e-4, 1e-4], "x"):
        with pytest.raises(InvalidParameterError, match="step"):
            FiniteDifferenceLimitState(ls_3r, step=bad)
