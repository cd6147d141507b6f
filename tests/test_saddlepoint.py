"""Saddle-point ball tails against closed forms and the exact tail."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats
from scipy.special import log_ndtr

from pinclear.errors import InvalidParameterError
from pinclear.mechanisms.robots import load_robot
from pinclear.mechanisms.serial import clearance_limit_state
from pinclear.reliability.gchisq import log_ball_exceedance
from pinclear.reliability.saddlepoint import log_ball_exceedance_spa


def _rel(log_a, log_b):
    return np.abs(np.expm1(np.asarray(log_a) - np.asarray(log_b)))


def _random_cases(rng, n, k):
    q, r = np.linalg.qr(rng.standard_normal((n, k, k)))
    q = q * np.sign(np.diagonal(r, axis1=1, axis2=2))[:, None, :]
    lam = 10.0 ** rng.uniform(-3.0, 0.0, (n, k))
    cov = np.einsum("bij,bj,bkj->bik", q, lam, q)
    mean = rng.standard_normal((n, k)) * 10.0 ** rng.uniform(-1.0, 1.3, (n, 1))
    return mean, cov, lam


def test_isotropic_noncentral_matches_ncx2():
    """X ~ N(m, s^2 I_3): P(||X|| > r) = ncx2.sf((r/s)^2, 3, (|m|/s)^2), tails to 1e-200."""
    s = 0.1
    nc = np.array([0.0, 0.5, 2.0, 9.0, 40.0])
    xs = np.array([8.0, 20.0, 60.0, 200.0, 900.0])
    mm, xx = np.meshgrid(nc, xs, indexing="ij")
    mm, xx = mm.ravel(), xx.ravel()
    mean = np.stack([np.sqrt(mm) * s, np.zeros_like(mm), np.zeros_like(mm)], axis=1)
    got = log_ball_exceedance_spa(mean, s**2 * np.eye(3), np.sqrt(xx) * s)
    ref = stats.ncx2.logsf(xx, 3, np.maximum(mm, 1e-300))
    upper = xx > 3.0 + mm + 5.0 * np.sqrt(6.0 + 4.0 * mm)  # well into the upper tail
    assert np.all(ref[upper] < -3.0)
    assert np.min(ref) < -300.0 and np.all(np.isfinite(got))
    # second-order Lugannani-Rice: relative error well below 1% in the tails
    assert np.max(_rel(got[upper], ref[upper])) < 5e-3


def test_one_dimensional_and_singular_covariances():
    """A rank-one covariance is a 1-D Gaussian: P(|mu + sigma z| > r) in closed form."""
    rng = np.random.default_rng(2)
    direction = rng.standard_normal(3)
    direction /= np.linalg.norm(direction)
    sigma, mu = 0.2, 0.3
    cov = sigma**2 * np.outer(direction, direction)
    for r in (0.9, 1.5, 3.0):
        got = float(log_ball_exceedance_spa(mu * direction, cov, r))
        ref = float(np.logaddexp(log_ndtr(-(r - mu) / sigma), log_ndtr(-(r + mu) / sigma)))
        assert abs(math.expm1(got - ref)) < 0.02, (r, got, ref)
    # an offset orthogonal to the variance: the constant part is removed exactly
    perp = np.cross(direction, [1.0, 0.0, 0.0])
    perp /= np.linalg.norm(perp)
    mean = mu * direction + 0.5 * perp
    got = float(log_ball_exceedance_spa(mean, cov, 1.5))
    r_eff = math.sqrt(1.5**2 - 0.25)
    ref = float(np.logaddexp(log_ndtr(-(r_eff - mu) / sigma), log_ndtr(-(r_eff + mu) / sigma)))
    assert abs(math.expm1(got - ref)) < 0.02
    # zero covariance: the indicator of ||mean|| > r; a constant part beyond r: certain
    assert float(log_ball_exceedance_spa([1.0, 0, 0], np.zeros((3, 3)), 0.5)) == 0.0
    assert float(log_ball_exceedance_spa([1.0, 0, 0], np.zeros((3, 3)), 1.5)) == -np.inf
    assert float(log_ball_exceedance_spa(2.0 * perp, cov, 1.5)) == 0.0


@pytest.mark.parametrize("k", [1, 2, 3, 5])
def test_random_generalised_cases_against_the_exact_tail(k):
    """Any dimension: bounded relative error against the exact contour integral."""
    rng = np.random.default_rng(10 + k)
    mean, cov, lam = _random_cases(rng, 3000, k)
    q_mean = np.sum(mean**2, axis=1) + lam.sum(axis=1)
    radius = np.sqrt(q_mean * 10.0 ** rng.uniform(0.1, 1.0, mean.shape[0]))
    got = log_ball_exceedance_spa(mean, cov, radius)
    ref = log_ball_exceedance(mean, cov, radius, rtol=1e-10)
    assert np.all(np.isfinite(got))
    rel = _rel(got, ref)
    assert np.max(rel) < 0.2
    assert np.median(rel) < 0.01


def test_closed_form_reduction_matches_lapack():
    """Large 3-D batches use the closed-form eigen-reduction, small ones LAPACK: same."""
    rng = np.random.default_rng(7)
    mean, cov, lam = _random_cases(rng, 1024, 3)
    radius = np.sqrt((np.sum(mean**2, axis=1) + lam.sum(axis=1)) * 3.0)
    whole = log_ball_exceedance_spa(mean, cov, radius)
    parts = np.concatenate(
        [
            log_ball_exceedance_spa(mean[i : i + 16], cov[i : i + 16], radius[i : i + 16])
            for i in range(0, 1024, 16)
        ]
    )
    np.testing.assert_allclose(whole, parts, rtol=1e-9, atol=1e-12)


def test_near_the_mean_is_finite_and_close():
    """r^2 = E[Q] (w ~ 0, the Lugannani-Rice singularity): the limit formula.

    Strongly skewed (nearly one-dimensional) laws are the worst case there, a few %.
    """
    rng = np.random.default_rng(4)
    mean, cov, lam = _random_cases(rng, 200, 3)
    radius = np.sqrt(np.sum(mean**2, axis=1) + lam.sum(axis=1))
    got = log_ball_exceedance_spa(mean, cov, radius * (1.0 + 1e-12))
    ref = log_ball_exceedance(mean, cov, radius * (1.0 + 1e-12), rtol=1e-10)
    assert np.all(np.isfinite(got))
    rel = _rel(got, ref)
    assert np.max(rel) < 0.1
    assert np.median(rel) < 0.01


def test_end_effector_conditional_laws():
    """The paper 3R's conditional laws: tiny error where the failure mass is."""
    robot = load_robot("paper_3r")
    ls = clearance_limit_state(
        robot.model, robot.model.createData(), np.array([0.3, -1.0, -1.2]), "ee", e_max=1.4e-3
    )
    a = np.random.default_rng(5).standard_normal((4000, 3)) * 1.5
    mean, cov = ls.conditional_gaussian(a)
    got = log_ball_exceedance_spa(mean, cov, ls.e_max)
    ref = log_ball_exceedance(mean, cov, ls.e_max, rtol=1e-10)
    rel = _rel(got, ref)
    assert np.min(ref) < -50.0
    assert np.max(rel) < 0.15
    weight = np.exp(ref - 0.5 * np.sum(a * a, axis=1) / 1.5**2 * (1.5**2 - 1.0))  # ~ phi p / q
    assert np.sum(weight * rel) / np.sum(weight) < 2e-3


def test_broadcasting_and_invalid_inputs():
    out = log_ball_exceedance_spa(np.zeros((2, 4, 3)), np.eye(3), 2.0)
    assert out.shape == (2, 4)
    ref = float(stats.chi2.logsf(4.0, 3))
    assert abs(math.expm1(float(out[0, 0]) - ref)) < 0.01
    with pytest.raises(InvalidParameterError, match="radius"):
        log_ball_exceedance_spa(np.zeros(3), np.eye(3), -1.0)
    with pytest.raises(InvalidParameterError, match="positive semi-definite"):
        log_ball_exceedance_spa(np.zeros(3), -np.eye(3), 1.0)
    with pytest.raises(InvalidParameterError, match="cov has shape"):
        log_ball_exceedance_spa(np.zeros(3), np.eye(2), 1.0)
