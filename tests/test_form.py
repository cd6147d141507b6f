"""FORM: exact on linear limit states, every design point on the elliptic cylinder,
and diagnostics that flag single-point FORM where it is far off (3R, large MC)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import norm

sys.path.insert(0, str(Path(__file__).parent))
from _analytic import EllipticCylinder, Linear  # noqa: E402

from pinclear.errors import InvalidParameterError, ReliabilityError  # noqa: E402
from pinclear.reliability import estimate  # noqa: E402
from pinclear.reliability.form import find_design_points, form, series_system  # noqa: E402


def test_form_exact_on_linear_limit_state():
    a = np.array([0.3, -0.5, 0.1, 0.7, 0.2, -0.4])
    ls = Linear(2.7, a, e_max=1e-3)
    res = form(ls, check=0)
    assert res.p_f == pytest.approx(norm.sf(2.7), rel=1e-9)
    assert res.extras["p_single"] == pytest.approx(norm.sf(2.7), rel=1e-9)
    (dp,) = res.design_points
    unit = a / np.linalg.norm(a)
    assert np.allclose(dp.u, 2.7 * unit, atol=1e-6)
    assert np.allclose(dp.importance, unit**2, atol=1e-9)
    assert res.std_error is None and res.n_evaluations > 0
    assert res.diagnostics.trusted and res.diagnostics.n_design_points == 1


def test_form_paper_mode_single_search_from_origin():
    ls = Linear(3.1, [1.0, 2.0, -1.0])
    res = form(ls, variant="single", check=0)
    assert res.p_f == pytest.approx(norm.sf(3.1), rel=1e-9)


def test_both_design_points_of_elliptic_cylinder():
    ls = EllipticCylinder(1 / 3.5, 0.5 / 3.5)
    points = find_design_points(ls)
    assert len(points) == 2
    for p in points:
        assert p.beta == pytest.approx(3.5, rel=1e-8)
        assert abs(p.u[0]) == pytest.approx(3.5, rel=1e-8)
    assert points[0].u[0] * points[1].u[0] < 0  # opposite
    # the saddles at +-(e/s2) e_1 (distance 7) are not design points
    assert all(abs(p.u[1]) < 1e-4 for p in points)


def test_multi_point_form_is_union_of_half_spaces():
    ls = EllipticCylinder(1 / 3.5, 0.5 / 3.5)
    multi = form(ls)
    single = form(ls, variant="nearest")
    # two opposite half-spaces are disjoint: the union is exactly twice one of them
    assert multi.p_f == pytest.approx(2 * norm.sf(3.5), rel=1e-6)
    assert single.p_f == pytest.approx(norm.sf(3.5), rel=1e-9)
    assert not single.diagnostics.trusted
    assert any("design points" in w for w in single.diagnostics.warnings)
    # the exact answer lies above both (negative curvature)
    assert ls.exact() > multi.p_f


def test_series_system_against_independent_half_spaces():
    # orthogonal normals: independent events, P(union) = 1 - prod(1 - p_i)
    betas = [2.0, 2.5, 3.0]
    alphas = np.eye(3)
    p, info = series_system(betas, alphas)
    expected = 1 - np.prod([norm.cdf(b) for b in betas])
    assert p == pytest.approx(expected, rel=1e-4)
    assert info["method"].startswith("exact")


def test_form_rejects_bad_input():
    with pytest.raises(ReliabilityError, match="lacks"):
        form(object())
    with pytest.raises(InvalidParameterError, match="variant"):
        form(Linear(2.0, [1.0, 0.0]), variant="double")
    with pytest.raises(InvalidParameterError, match="n_starts"):
        find_design_points(Linear(2.0, [1.0, 0.0]), n_starts=-1)
    for variant in ("multi", "single"):
        for bad, match in (
            ({"tol": 2.0}, "tol"),
            ({"max_iter": 0}, "max_iter"),
            ({"check": -1}, "check"),
            ({"n_starts": 1.5}, "n_starts"),
        ):
            with pytest.raises(InvalidParameterError, match=match):
                form(Linear(2.0, [1.0, 0.0]), variant=variant, **bad)


def test_variants_nearest_and_single_differ_only_in_the_search():
    ls = EllipticCylinder(1 / 3.5, 0.5 / 3.5)
    nearest = form(ls, variant="nearest", check=0)
    assert nearest.diagnostics.n_design_points == 2
    assert nearest.extras["p_multi"] == pytest.approx(2 * norm.sf(3.5), rel=1e-6)
    # the paper's search from the origin: g has no gradient there, no design point
    with pytest.raises(ReliabilityError, match="origin"):
        form(ls, variant="single", check=0)
    plane = Linear(2.2, [1.0, 1.0, 0.0])
    single = form(plane, variant="single", check=0)
    assert single.diagnostics.n_design_points == 1
    assert single.p_f == pytest.approx(norm.sf(2.2), rel=1e-9)
    # one iHLRF run and no ray scans: far fewer evaluations than the multi-start search
    assert single.n_evaluations < form(plane, variant="nearest", check=0).n_evaluations / 10


def test_non_finite_limit_state_is_an_error_not_nan():
    class Broken(Linear):
        def value(self, u):
            return np.full(np.atleast_2d(u).shape[0], np.nan)

    with pytest.raises(ReliabilityError, match="non-finite"):
        form(Broken(2.0, [1.0, 1.0]), check=0)


@pytest.fixture(scope="module")
def ls_3r(robot_3r):
    from pinclear.mechanisms.serial import clearance_limit_state

    return clearance_limit_state(robot_3r.model, robot_3r.model.createData(), np.zeros(3), "ee")


@pytest.fixture(scope="module")
def mc_3r(ls_3r):
    return estimate(ls_3r, "mc", n_samples=2_000_000, seed=123)


def test_single_point_form_flagged_on_3r(ls_3r, mc_3r):
    single = form(ls_3r, variant="single")
    # the paper's FORM is far off at this pose (several design points, strong curvature)
    assert single.p_f / mc_3r.p_f > 2.0
    assert not single.diagnostics.trusted
    assert single.diagnostics.warnings


def test_multi_point_form_and_sorm_on_3r(ls_3r, mc_3r):
    multi = form(ls_3r)
    assert multi.diagnostics.n_design_points >= 3
    # first order on a strongly curved surface: within a factor, and flagged
    assert 1 / 10 < multi.p_f / mc_3r.p_f < 10
    assert not multi.diagnostics.trusted
    s = estimate(ls_3r, "sorm", design_points=multi.design_points)
    # second order at every design point: close to the large MC
    assert s.p_f == pytest.approx(mc_3r.p_f, rel=0.3)


def test_series_system_is_a_function_of_its_inputs():
    # Genz's integration is randomised: the answer must not depend on numpy's global state
    betas = [2.0, 2.3, 2.6, 3.0]
    alphas = np.linalg.qr(np.random.default_rng(4).standard_normal((4, 4)))[0] @ np.diag([1.0, 0.8, 0.6, 0.4])
    alphas = alphas / np.linalg.norm(alphas, axis=1, keepdims=True)
    np.random.seed(1)  # noqa: NPY002 (the legacy global state is what scipy used)
    first, _ = series_system(betas, alphas)
    np.random.seed(2)  # noqa: NPY002
    second, _ = series_system(betas, alphas)
    assert first == second
