"""SORM: curvature sign convention, the three formulas against their closed forms,
FORM = SORM at zero curvature, undefined formulas reported, never NaN."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import norm

sys.path.insert(0, str(Path(__file__).parent))
from _analytic import EllipticCylinder, Linear, Paraboloid  # noqa: E402

from pinclear.errors import InvalidParameterError, ReliabilityError  # noqa: E402
from pinclear.reliability.result import DesignPoint  # noqa: E402
from pinclear.reliability.sorm import sorm  # noqa: E402


def _closed_forms(beta, kappa):
    """Breitung, Hohenbichler, Tvedt written out independently of the module."""
    k = np.asarray(kappa, float)
    pf = norm.cdf(-beta)
    br = pf / math.sqrt(np.prod(1 + beta * k))
    psi = norm.pdf(beta) / pf
    ho = pf / math.sqrt(np.prod(1 + psi * k))
    t1 = np.prod(1 / np.sqrt(1 + beta * k))
    t2 = np.prod(1 / np.sqrt(1 + (beta + 1) * k))
    t3 = np.real(np.prod(1 / np.sqrt(1 + (beta + 1j) * k)))
    c = beta * pf - norm.pdf(beta)
    tv = pf * t1 + c * (t1 - t2) + (beta + 1) * c * (t1 - t3)
    return br, ho, tv


def test_zero_curvature_sorm_equals_form():
    ls = Linear(3.2, [1.0, -2.0, 0.5, 0.3])
    res = sorm(ls, formula="all", check=0)
    for name in ("breitung", "hohenbichler", "tvedt"):
        assert res.extras["p_by_formula"][name] == pytest.approx(norm.sf(3.2), rel=1e-9)
    assert res.diagnostics.trusted and res.diagnostics.undefined == ()


@pytest.mark.parametrize("scale", [1.0, 1e-3])
def test_paraboloid_curvatures_and_sign(scale):
    kappa = [0.3, -0.1, 0.05, 0.2]
    ls = Paraboloid(2.5, kappa, scale=scale)
    res = sorm(ls, formula="breitung", variant="nearest", check=0)
    (dp,) = res.design_points
    assert dp.beta == pytest.approx(2.5, rel=1e-9)
    assert np.allclose(np.sort(dp.curvatures), np.sort(kappa), atol=1e-9)
    br, ho, tv = _closed_forms(2.5, kappa)
    per = res.extras["per_point"][0]
    assert per["breitung"] == pytest.approx(br, rel=1e-10)
    assert per["hohenbichler"] == pytest.approx(ho, rel=1e-10)
    assert per["tvedt"] == pytest.approx(tv, rel=1e-10)
    assert res.p_f == pytest.approx(br, rel=1e-10)


def test_positive_curvature_means_sorm_below_form():
    ls = Paraboloid(3.0, [0.4, 0.4])
    res = sorm(ls, formula="breitung", variant="nearest", check=0)
    assert res.p_f < norm.sf(3.0)


def test_tvedt_near_exact_on_symmetric_paraboloid():
    ls = Paraboloid(3.0, [0.1] * 4)
    exact = ls.exact_equal_kappa()
    res = sorm(ls, formula="all", variant="nearest", check=0)
    by = res.extras["p_by_formula"]
    assert by["tvedt"] == pytest.approx(exact, rel=0.01)
    assert abs(by["tvedt"] - exact) < abs(by["breitung"] - exact)


def test_elliptic_cylinder_curvature_and_multi_point_sorm():
    s1, s2 = 1 / 3.5, 0.5 / 3.5
    ls = EllipticCylinder(s1, s2)
    res = sorm(ls, formula="breitung")
    assert res.diagnostics.n_design_points == 2
    for dp in res.design_points:
        # curvature of the ellipse at the end of its minor axis, towards the origin
        assert dp.curvatures.min() == pytest.approx(-(s2**2) / (s1 * ls.e), rel=1e-6)
    # two disjoint tangent regions: twice Breitung with 1 + beta kappa = 1 - s2^2/s1^2
    expected = 2 * norm.sf(3.5) / math.sqrt(1 - (s2 / s1) ** 2)
    assert res.p_f == pytest.approx(expected, rel=1e-5)
    assert res.p_f == pytest.approx(ls.exact(), rel=0.05)


def test_undefined_formula_is_reported_not_zero_or_nan():
    ls = EllipticCylinder(1 / 3.5, 0.5 / 3.5)
    # the end of the major axis is a saddle of the distance: 1 + beta kappa < 0 there
    saddle = np.zeros(ls.dim)
    saddle[1] = ls.e / ls.s2
    dp = DesignPoint(u=saddle, beta=float(saddle[1]), importance=np.eye(ls.dim)[1])
    res = sorm(ls, formula="breitung", design_points=(dp,), check=0)
    assert "breitung" in res.diagnostics.undefined
    assert res.extras["p_by_formula"]["breitung"] is None
    assert math.isfinite(res.p_f) and res.p_f > 0
    assert res.p_f == pytest.approx(norm.sf(7.0), rel=1e-9)  # FORM stood in, and said so
    assert not res.diagnostics.trusted
    assert any("undefined" in w for w in res.diagnostics.warnings)


def test_sorm_needs_hessian():
    class NoHessian:
        dim, e_max = 2, 1.0

        def value(self, u):
            return 2.0 - np.atleast_2d(u)[:, 0]

        def gradient(self, u):
            return np.array([-1.0, 0.0])

    with pytest.raises(ReliabilityError, match="hessian"):
        sorm(NoHessian())
    with pytest.raises(InvalidParameterError, match="formula"):
        sorm(Linear(2.0, [1.0]), formula="laplace")
