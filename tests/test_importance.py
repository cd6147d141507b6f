"""Importance sampling: unbiased against closed forms and a large MC, and a coverage
check that flags a proposal missing a design point."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import norm

sys.path.insert(0, str(Path(__file__).parent))
from _analytic import EllipticCylinder, Linear  # noqa: E402

from pinclear.errors import InvalidParameterError  # noqa: E402
from pinclear.reliability import estimate  # noqa: E402
from pinclear.reliability.form import find_design_points  # noqa: E402
from pinclear.reliability.importance import importance_sampling  # noqa: E402


def test_linear_limit_state():
    ls = Linear(4.0, [1.0, 1.0, -1.0, 0.5, 0.0])
    res = importance_sampling(ls, target_cov=0.02, seed=1)
    exact = norm.sf(4.0)
    assert abs(res.p_f - exact) < 4.5 * res.std_error
    assert res.cov <= 0.02 and res.diagnostics.trusted
    assert res.diagnostics.proposal_covers_failure_set is True


def test_elliptic_cylinder_against_quadrature():
    ls = EllipticCylinder(1 / 3.5, 0.5 / 3.5)
    res = importance_sampling(ls, target_cov=0.02, seed=2)
    assert res.diagnostics.n_design_points == 2
    assert abs(res.p_f - ls.exact()) < 4.5 * res.std_error
    assert res.diagnostics.trusted


def test_missed_design_point_is_flagged():
    ls = EllipticCylinder(1 / 3.5, 0.5 / 3.5)
    points = find_design_points(ls)
    # no defensive component: the missed half is then (almost) never sampled
    res = importance_sampling(
        ls, design_points=points[:1], refine=False, n_samples=40_000, defensive=0.0, seed=3
    )
    # centred on one of the two design points, the sampler sees half the failure set
    # and its own CoV looks fine...
    assert res.p_f < 0.7 * ls.exact()
    assert res.cov < 0.05
    # ...but failure samples drawn independently of the proposal give it away
    assert res.diagnostics.proposal_covers_failure_set is False
    assert not res.diagnostics.trusted
    assert any("misses part of the failure set" in w for w in res.diagnostics.warnings)


def test_refinement_recovers_the_missed_point():
    ls = EllipticCylinder(1 / 3.5, 0.5 / 3.5)
    points = find_design_points(ls)
    res = importance_sampling(ls, design_points=points[:1], refine=True, target_cov=0.03, seed=4)
    assert res.diagnostics.n_design_points == 2
    assert abs(res.p_f - ls.exact()) < 4.5 * res.std_error


def test_bad_options():
    ls = Linear(2.0, [1.0, 0.0])
    with pytest.raises(InvalidParameterError, match="defensive"):
        importance_sampling(ls, defensive=1.0)
    with pytest.raises(InvalidParameterError, match="shape"):
        importance_sampling(ls, shape="wide")


def test_3r_against_large_monte_carlo(robot_3r):
    from pinclear.mechanisms.serial import clearance_limit_state

    ls = clearance_limit_state(robot_3r.model, robot_3r.model.createData(), np.array([0.0, 0.3, -1.2]), "ee")
    mc = estimate(ls, "mc", n_samples=1_000_000, seed=11)
    res = estimate(ls, "is", target_cov=0.02, seed=12)
    assert abs(res.p_f - mc.p_f) < 4.5 * np.hypot(res.std_error, mc.std_error)
    assert res.diagnostics.trusted
    assert res.n_evaluations < mc.n_evaluations


def test_single_angle_mirrors_complete_the_design_points(robot_3r):
    """Table-2 pose b of the 3R (q2, q3 = 45, 30 deg), p_f ~ 9e-6: without the mirror starts
    the search from seed 0 missed two of the five design points that carry probability
    and IS came out 4% low (4 standard errors) yet trusted. Checked against the exact
    conditional method (an independent estimator of the same p_f)."""
    from pinclear.mechanisms.serial import clearance_limit_state

    ls = clearance_limit_state(
        robot_3r.model, robot_3r.model.createData(), np.radians([0.0, 45.0, 30.0]), "ee"
    )
    exact = estimate(ls, "exact", target_cov=0.005, seed=3)
    res = estimate(ls, "is", target_cov=0.01, seed=0)
    betas = sorted(p.beta for p in res.design_points)
    assert sum(b < betas[0] + 1.5 for b in betas) >= 5, betas  # 2 without the mirror starts
    assert abs(res.p_f - exact.p_f) < 3.5 * np.hypot(res.std_error, exact.std_error), (res.p_f, exact.p_f)


@pytest.mark.parametrize("stacked", [False, True])
def test_mixture_log_weight_against_scipy_densities(stacked):
    """Both evaluation orders of log(phi / q), for both kinds of component factor,
    against a mixture density assembled from scipy's multivariate normals."""
    from scipy.stats import multivariate_normal

    from pinclear.reliability.mixture import DefensiveMixture

    gen = np.random.default_rng(0)
    means = np.array([[2.0, -1.0, 0.5], [-1.5, 0.0, 2.5]])
    raw = gen.standard_normal((2, 3, 3))
    covs = raw @ np.swapaxes(raw, -1, -2) + 0.3 * np.eye(3)
    axes = np.linalg.qr(gen.standard_normal((2, 3, 3)))[0]
    stds = np.array([[0.5, 1.0, 2.0], [1.5, 0.8, 0.7]])
    u = 2.0 * gen.standard_normal((50, 3))
    built = [
        (DefensiveMixture.from_covariances([0.2, 0.5, 0.3], means, covs), covs, 0.2, [0.5, 0.3]),
        (
            DefensiveMixture.from_principal_axes(0.1, [0.6, 0.3], means, axes, stds),
            axes * stds[:, None, :] ** 2 @ np.swapaxes(axes, -1, -2),
            0.1,
            [0.6, 0.3],
        ),
    ]
    for mixture, c, w0, w in built:
        q = w0 * multivariate_normal(np.zeros(3)).pdf(u) + sum(
            wk * multivariate_normal(m, ck).pdf(u) for wk, m, ck in zip(w, means, c, strict=True)
        )
        expected = multivariate_normal(np.zeros(3)).logpdf(u) - np.log(q)
        np.testing.assert_allclose(mixture.log_weight(u, stacked=stacked), expected, rtol=1e-10, atol=1e-10)


def test_mixture_draws_have_the_component_moments():
    """component_points and sample: means and covariances of the draws (4-sigma bands)."""
    from pinclear.reliability.mixture import DefensiveMixture

    mean = np.array([[3.0, -2.0]])
    cov = np.array([[[2.0, 0.6], [0.6, 0.5]]])
    mixture = DefensiveMixture.from_covariances([0.25, 0.75], mean, cov)
    gen = np.random.default_rng(1)
    n = 200_000
    pts = mixture.component_points(1, gen.standard_normal((n, 2)))
    np.testing.assert_allclose(pts.mean(axis=0), mean[0], atol=4 * np.sqrt(2.0 / n))
    np.testing.assert_allclose(np.cov(pts.T), cov[0], atol=0.03)
    draws = mixture.sample(gen, n)
    # mixture mean 0.75 m; the share of points near the component's mean is about 0.75
    np.testing.assert_allclose(draws.mean(axis=0), 0.75 * mean[0], atol=0.02)
    wider = mixture.widened(2.0)
    np.testing.assert_allclose(wider.bases[0] @ wider.bases[0].T, 4.0 * cov[0], rtol=1e-12)
    np.testing.assert_allclose(wider.weights, mixture.weights, rtol=1e-15)


def test_defensive_share_bounds_the_weight():
    """phi / q <= 1 / w_0 everywhere (the defensive mixture's point)."""
    from pinclear.reliability.mixture import DefensiveMixture

    mixture = DefensiveMixture.from_covariances([0.1, 0.9], [[4.0, 4.0]], [np.eye(2) * 0.01])
    u = np.random.default_rng(2).uniform(-8, 8, (10_000, 2))
    for stacked in (False, True):
        assert np.max(mixture.log_weight(u, stacked=stacked)) <= np.log(10.0) + 1e-12


def test_cross_entropy_step_on_a_half_space():
    """One EM step on draws of the design-point mixture of ``u_1 > beta``: the component
    moves towards the conditional law of the failure set, mean ``phi(beta) / Phi(-beta)``
    along the normal (closed form), with a variance below 1 (the truncated normal's is
    ``1 + beta m - m^2``, clipped to the floor 0.4); the defensive share is kept, so
    ``phi / q <= 1 / w_0``; and the per-sample CoV falls (1.9 -> 1.5 here: the copy of the
    old component keeps 30% of the weight)."""
    from pinclear.reliability.importance import REFIT_KEEP, REFIT_VAR, _draw, cross_entropy_step
    from pinclear.reliability.mixture import DefensiveMixture

    beta = 3.0
    ls = Linear(beta, [1.0, 0.0, 0.0])
    from pinclear.reliability.diagnostics import wrap

    cls = wrap(ls)
    points = find_design_points(ls)
    mixture = DefensiveMixture.from_principal_axes(
        0.05, [0.95], np.array([p.u for p in points[:1]]), np.eye(3)[None], np.ones((1, 3))
    )
    gen = np.random.default_rng(5)
    u, fail, w = _draw(cls, mixture, gen, 20_000)
    refit, n_fit = cross_entropy_step(mixture, u, w)
    assert n_fit == 1
    normal = points[0].u / np.linalg.norm(points[0].u)
    m_fit = refit.means[0] @ normal
    m_exact = norm.pdf(beta) / norm.sf(beta)
    assert abs(m_fit - m_exact) < 0.05, (m_fit, m_exact)
    factor = refit.bases[0] * refit.stds[0][None, :]
    var_normal = normal @ (factor @ factor.T) @ normal
    assert REFIT_VAR[0] - 1e-9 <= var_normal < 1.0
    np.testing.assert_allclose(refit.weights[0], 0.05, rtol=1e-12)
    np.testing.assert_allclose(refit.weights[2], 0.95 * REFIT_KEEP, rtol=1e-12)  # the old copy
    far = 6.0 * gen.standard_normal((5000, 3))
    assert np.max(refit.log_weight(far)) <= np.log(1 / 0.05) + 1e-12
    _, _, w_old = _draw(cls, mixture, gen, 100_000)
    _, _, w_new = _draw(cls, refit, gen, 100_000)
    assert w_new.std() / w_new.mean() < 0.9 * w_old.std() / w_old.mean()
    assert abs(w_new.mean() - norm.sf(beta)) < 4.0 * w_new.std() / np.sqrt(w_new.size)


def test_refit_on_and_off_agree_with_the_closed_form():
    ls = Linear(3.5, [1.0, -0.5, 0.25, 0.0])
    exact = norm.sf(3.5)
    for refit in (True, False):
        res = importance_sampling(ls, target_cov=0.02, seed=6, refit=refit)
        assert abs(res.p_f - exact) < 4.0 * res.std_error, (refit, res.p_f, exact)
        assert res.diagnostics.trusted
        assert (res.diagnostics.details["n_refitted_components"] > 0) is refit
    with pytest.raises(InvalidParameterError, match="refit"):
        importance_sampling(ls, refit="yes")
