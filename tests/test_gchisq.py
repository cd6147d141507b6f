"""Gaussian ball tails against closed forms, quadrature and Monte Carlo."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate, stats
from scipy.special import log_ndtr

from pinclear.errors import InvalidParameterError
from pinclear.reliability.gchisq import (
    ball_exceedance,
    ball_probability,
    log_ball_exceedance,
    log_ball_tails,
)


def _random_rotation(rng, k):
    q, r = np.linalg.qr(rng.standard_normal((k, k)))
    return q * np.sign(np.diag(r))


def _log_sf_3d_isotropic(a: float, b: float) -> float:
    """log P(||z + a e|| > b), z ~ N(0, I_3): Marcum Q_{3/2} in closed form.

    ``Phi(-(b-a)) + Phi(-(b+a)) + (phi(b-a) - phi(b+a)) / a`` with every term
    positive (the last one written as ``phi(b-a) (1 - exp(-2ab)) / a``).
    """
    t1 = log_ndtr(-(b - a))
    t2 = log_ndtr(-(b + a))
    t3 = -0.5 * math.log(2 * math.pi) - 0.5 * (b - a) ** 2 + math.log(-math.expm1(-2 * a * b)) - math.log(a)
    return float(np.logaddexp(np.logaddexp(t1, t2), t3))


def _log_sf_1d(mu: float, sigma: float, r: float) -> float:
    """log P(|mu + sigma z| > r)."""
    return float(np.logaddexp(log_ndtr(-(r - mu) / sigma), log_ndtr(-(r + mu) / sigma)))


@pytest.mark.parametrize("k", [1, 2, 3, 5])
def test_central_isotropic_matches_chi2(k):
    """Isotropic zero-mean: P(Q > x) = chi2_k.sf(x / s2), both tails, 1e-300 included."""
    s2 = 2.5e-8
    xs = np.array([1e-6, 0.01, 0.5, 1.0, k, 3.0 * k, 20.0, 60.0, 150.0, 400.0, 1300.0])
    lu, ll = log_ball_tails(np.zeros((xs.size, k)), s2 * np.eye(k), np.sqrt(xs * s2))
    ref_u = stats.chi2.logsf(xs, k)
    ref_l = stats.chi2.logcdf(xs, k)
    # relative accuracy near machine precision (the condition number of the tail
    # with respect to x is about x / 2, hence the x-dependent allowance)
    tol = 1e-13 * np.maximum(1.0, xs)
    assert np.all(np.abs(np.expm1(lu - ref_u)) < tol)
    assert np.all(np.abs(np.expm1(ll - ref_l)) < tol)
    # the 1e-9 and 1e-30 tails in particular
    for p in (1e-9, 1e-30):
        x = stats.chi2.isf(p, k)
        got = ball_exceedance(np.zeros(k), s2 * np.eye(k), math.sqrt(x * s2))
        assert abs(got / p - 1.0) < 1e-12


def test_noncentral_isotropic_matches_ncx2_and_closed_form():
    """Non-central isotropic 3-D: against scipy's ncx2 and the Marcum closed form."""
    rng = np.random.default_rng(3)
    sigma = 1e-4
    for a, p in [(0.5, 1e-9), (3.0, 1e-9), (8.0, 1e-9), (2.0, 1e-30), (10.0, 1e-30), (1.0, 0.3)]:
        b = math.sqrt(stats.ncx2.isf(p, 3, a * a))
        direction = rng.standard_normal(3)
        direction /= np.linalg.norm(direction)
        rot = _random_rotation(rng, 3)
        got = float(log_ball_exceedance(a * sigma * direction, sigma**2 * rot @ np.eye(3) @ rot.T, b * sigma))
        closed = _log_sf_3d_isotropic(a, b)
        assert abs(math.expm1(got - closed)) < 1e-11 * max(1.0, b * b)
        assert abs(math.expm1(got - stats.ncx2.logsf(b * b, 3, a * a))) < 1e-6


def test_many_random_isotropic_cases():
    """Hundreds of random isotropic cases, tails from 0.5 to 1e-250, both tails."""
    rng = np.random.default_rng(11)
    n = 400
    a = 10 ** rng.uniform(-2, 1.5, n)
    b = 10 ** rng.uniform(-1.5, 1.5, n)
    sigma = 10 ** rng.uniform(-6, 1, n)
    d = rng.standard_normal((n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    lu, ll = log_ball_tails(a[:, None] * sigma[:, None] * d, sigma[:, None, None] ** 2 * np.eye(3), b * sigma)
    for i in range(n):
        ref = _log_sf_3d_isotropic(a[i], b[i])
        if ref < -575.0:  # below 1e-250
            continue
        tol = 1e-11 * max(1.0, b[i] ** 2)
        assert abs(math.expm1(lu[i] - ref)) < tol, (a[i], b[i])
        if ref > -0.05:  # the lower tail is the small one: compare it too
            assert abs(math.expm1(ll[i] - math.log(-math.expm1(ref)))) < 1e-9, (a[i], b[i])


def test_one_dimensional_closed_form():
    """k = 1: P(|X| > r) = Phi((mu - r)/s) + Phi(-(mu + r)/s), to 1e-250."""
    rng = np.random.default_rng(5)
    n = 300
    mu = rng.uniform(-30, 30, n)
    s = 10 ** rng.uniform(-3, 2, n)
    r = np.abs(mu) * rng.uniform(0, 2, n) + s * rng.uniform(0, 10, n)
    lu = log_ball_exceedance(mu[:, None] * 1.0, s[:, None, None] ** 2, r)
    for i in range(n):
        ref = _log_sf_1d(mu[i], s[i], r[i])
        if ref < -575.0:
            continue
        assert abs(math.expm1(lu[i] - ref)) < 1e-11 * max(1.0, (r[i] / s[i]) ** 2), i


def _log_sf_2d_quadrature(m1, m2, s1, s2, r):
    """P(X1^2 + X2^2 > r^2), independent normals, by quad over X1 of 1-D tails.

    Split as the mass of |X1| > r plus the integral over |X1| <= r of the 1-D tail
    of X2 beyond sqrt(r^2 - X1^2): all positive, no cancellation.
    """
    outside = np.logaddexp(log_ndtr(-(r - m1) / s1), log_ndtr(-(r + m1) / s1))

    def inner_log(x1):
        rho = math.sqrt(max(r * r - x1 * x1, 0.0))
        return _log_sf_1d(m2, s2, rho) + stats.norm.logpdf(x1, m1, s1)

    # integrate exp(inner_log - shift) over [-r, r] with the peak as a breakpoint
    grid = np.linspace(-r, r, 4001)
    vals = np.array([inner_log(x) for x in grid])
    shift = vals.max()
    peak = float(grid[np.argmax(vals)])
    pts = sorted({-r, peak, r})
    total = 0.0
    for lo, hi in zip(pts[:-1], pts[1:], strict=False):
        if hi > lo:
            total += integrate.quad(
                lambda x: math.exp(inner_log(x) - shift), lo, hi, epsabs=0.0, epsrel=1e-13, limit=400
            )[0]
    return float(np.logaddexp(outside, math.log(total) + shift))


@pytest.mark.parametrize(
    "m1, m2, s1, s2, r",
    [
        (0.3, -0.1, 1.0, 0.2, 1.5),  # bulk
        (0.0, 0.0, 1.0, 0.1, 6.5),  # ~1e-10 tail along the wide axis
        (1.0, 0.5, 1.0, 0.05, 11.0),  # ~1e-22
        (2.0, 3.0, 0.3, 1.0, 9.0),  # mean off-axis, tail ~1e-7
    ],
)
def test_anisotropic_two_dimensional_quadrature(m1, m2, s1, s2, r):
    rot = _random_rotation(np.random.default_rng(7), 2)
    mean = rot @ np.array([m1, m2])
    cov = rot @ np.diag([s1**2, s2**2]) @ rot.T
    got = float(log_ball_exceedance(mean, cov, r))
    ref = _log_sf_2d_quadrature(m1, m2, s1, s2, r)
    assert abs(math.expm1(got - ref)) < 1e-9


def test_anisotropic_three_dimensional_monte_carlo():
    """Bulk probabilities of a correlated 3-D Gaussian against 2e6 samples."""
    rng = np.random.default_rng(2)
    a = rng.standard_normal((3, 3)) * np.array([1.0, 0.3, 0.05])
    cov = a @ a.T * 1e-8
    mean = np.array([1e-4, -5e-5, 2e-5])
    n = 2_000_000
    x = mean + rng.standard_normal((n, 3)) @ np.linalg.cholesky(cov).T
    norms = np.linalg.norm(x, axis=1)
    for r in (5e-5, 1.2e-4, 2.5e-4):
        p_mc = np.mean(norms > r)
        se = math.sqrt(p_mc * (1 - p_mc) / n)
        got = float(ball_exceedance(mean, cov, r))
        assert abs(got - p_mc) < 4.5 * se + 1e-12
        assert abs(float(ball_probability(mean, cov, r)) - (1 - got)) < 1e-14


def test_singular_covariance_reduces_to_lower_dimension():
    """A planar case (zero variance out of plane) equals the 2-D tail at sqrt(r^2 - m3^2)."""
    m1, m2, s1, s2 = 0.2, 0.1, 1.0, 0.3
    m3, r = 0.8, 3.0
    mean = np.array([m1, m2, m3])
    cov = np.diag([s1**2, s2**2, 0.0])
    rot = _random_rotation(np.random.default_rng(9), 3)
    got = float(log_ball_exceedance(rot @ mean, rot @ cov @ rot.T, r))
    ref = _log_sf_2d_quadrature(m1, m2, s1, s2, math.sqrt(r * r - m3 * m3))
    assert abs(math.expm1(got - ref)) < 1e-9
    # rank one inside three dimensions: a 1-D closed form
    cov1 = np.diag([0.0, 0.04, 0.0])
    mean1 = np.array([0.3, 0.1, -0.2])
    r1 = 1.5
    ref1 = _log_sf_1d(0.1, 0.2, math.sqrt(r1**2 - 0.3**2 - 0.2**2))
    assert abs(math.expm1(float(log_ball_exceedance(mean1, cov1, r1)) - ref1)) < 1e-11


def test_zero_covariance_is_an_indicator():
    mean = np.array([[3e-4, 0.0, 4e-4], [1e-4, 1e-4, 0.0]])
    got = ball_exceedance(mean, np.zeros((2, 3, 3)), 4.9e-4)
    np.testing.assert_array_equal(got, [1.0, 0.0])
    np.testing.assert_array_equal(ball_probability(mean, np.zeros((2, 3, 3)), 4.9e-4), [0.0, 1.0])
    # constant part beyond the radius with some variance left: certain exceedance
    assert ball_exceedance([2.0, 0.0], np.diag([0.0, 1.0]), 1.0) == 1.0


def test_broadcasting_and_shapes():
    mean = np.zeros((4, 2, 3))
    cov = np.eye(3)
    radius = np.array([1.0, 2.0])
    out = ball_exceedance(mean, cov, radius)
    assert out.shape == (4, 2)
    np.testing.assert_allclose(out[0], stats.chi2.sf(radius**2, 3), rtol=1e-13)
    assert ball_exceedance(np.zeros(3), np.eye(3), 1.0).shape == ()


def test_rtol_option_controls_accuracy():
    x = 30.0
    ref = stats.chi2.sf(x, 3)
    for rtol in (1e-3, 1e-6, 1e-10):
        got = float(ball_exceedance(np.zeros(3), np.diag([1.0, 0.3, 0.01]), math.sqrt(x), rtol=rtol))
        fine = float(ball_exceedance(np.zeros(3), np.diag([1.0, 0.3, 0.01]), math.sqrt(x)))
        assert abs(got / fine - 1.0) < rtol
    assert ref > 0  # sanity of the reference call itself


@pytest.mark.parametrize(
    "mean, cov, radius, match",
    [
        (np.zeros(3), np.eye(2), 1.0, "cov has shape"),
        (np.zeros(3), np.eye(3), -1.0, "radius"),
        (np.zeros(3), -np.eye(3), 1.0, "positive semi-definite"),
        (np.array([np.nan, 0, 0]), np.eye(3), 1.0, "finite"),
        (0.0, np.eye(1), 1.0, "shape"),
    ],
)
def test_invalid_inputs_raise(mean, cov, radius, match):
    with pytest.raises(InvalidParameterError, match=match):
        ball_exceedance(mean, cov, radius)


def test_invalid_rtol_raises():
    with pytest.raises(InvalidParameterError, match="rtol"):
        ball_exceedance(np.zeros(3), np.eye(3), 1.0, rtol=0.5)
