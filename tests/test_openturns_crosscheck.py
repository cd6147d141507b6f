"""FORM and SORM against OpenTURNS (a second library) on the same limit states.

OpenTURNS finds its own design point (Abdo-Rackwitz from our design point's
neighbourhood) with the derivatives we hand it, and computes its own curvatures and
SORM formulas; we compare beta and the Breitung, Hohenbichler and Tvedt
probabilities at the same design point.
"""

from __future__ import annotations

import numpy as np
import pytest

ot = pytest.importorskip("openturns")

from pinclear.mechanisms.robots import load_robot  # noqa: E402
from pinclear.mechanisms.serial import clearance_limit_state  # noqa: E402
from pinclear.reliability.form import find_design_points, form  # noqa: E402
from pinclear.reliability.sorm import sorm  # noqa: E402


class Paraboloid:
    """g = beta - u_0 + 0.5 sum_j k_j u_j^2 + 0.1 u_1 u_2 (tilted, curved)."""

    clearance = None  # not built from a clearance spec

    def __init__(self, beta, kappa):
        self.beta = beta
        self.kappa = np.asarray(kappa, float)
        self.dim = 1 + self.kappa.size
        self.e_max = 1.0
        self.h = np.zeros((self.dim, self.dim))
        self.h[1:, 1:] = np.diag(self.kappa)
        self.h[1, 2] = self.h[2, 1] = 0.1

    def value(self, u):
        u = np.atleast_2d(u)
        return self.beta - u[:, 0] + 0.5 * np.einsum("ij,jk,ik->i", u, self.h, u)

    def gradient(self, u):
        g = self.h @ np.asarray(u, float)
        g[0] -= 1.0
        return g

    def hessian(self, u):
        return self.h.copy()


def _ot_sorm(ls, start):
    dim = ls.dim
    f = ot.PythonFunction(
        dim,
        1,
        func=lambda x: [float(ls.value(np.array(x)[None])[0])],
        gradient=lambda x: [[v] for v in ls.gradient(np.array(x))],
        hessian=lambda x: [[[v] for v in row] for row in ls.hessian(np.array(x))],
    )
    dist = ot.Normal(dim)
    vect = ot.RandomVector(dist)
    event = ot.ThresholdEvent(ot.CompositeRandomVector(f, vect), ot.Less(), 0.0)
    algo = ot.AbdoRackwitz()
    algo.setMaximumIterationNumber(500)
    algo.setMaximumAbsoluteError(1e-10)
    algo.setMaximumRelativeError(1e-10)
    algo.setMaximumResidualError(1e-12)
    algo.setMaximumConstraintError(1e-12)
    algo.setStartingPoint(ot.Point(list(start)))  # OpenTURNS 1.28 dropped the 3-argument SORM
    s = ot.SORM(algo, event)
    s.run()
    return s.getResult()


def _compare(ls, point, ours, rel):
    """Same design point, same beta, same three SORM values (to ``rel``)."""
    res = _ot_sorm(ls, point.u * 0.98)
    assert np.allclose(np.array(res.getStandardSpaceDesignPoint()), point.u, atol=1e-4)
    assert res.getHasoferReliabilityIndex() == pytest.approx(point.beta, rel=1e-6)
    by = ours.extras["per_point"][0]
    assert by["breitung"] == pytest.approx(res.getEventProbabilityBreitung(), rel=rel)
    assert by["hohenbichler"] == pytest.approx(res.getEventProbabilityHohenbichler(), rel=rel)
    assert by["tvedt"] == pytest.approx(res.getEventProbabilityTvedt(), rel=rel)


def test_paraboloid_matches_openturns():
    ls = Paraboloid(2.5, [0.2, -0.1, 0.3, 0.05])
    ours = sorm(ls, formula="all", check=0, variant="nearest")
    _compare(ls, ours.design_points[0], ours, rel=1e-6)


def test_3r_design_point_matches_openturns():
    robot = load_robot("paper_3r")
    data = robot.model.createData()
    ls = clearance_limit_state(robot.model, data, np.array([0.0, 0.3, -1.2]), "ee")
    points = find_design_points(ls, n_starts=4)
    f = form(ls, design_points=points[:1], check=0, variant="single")
    ours = sorm(ls, formula="all", design_points=points[:1], check=0, variant="single")
    assert f.p_f == pytest.approx(ours.extras["p_form_single"], rel=1e-12)
    # the two optimisers stop within ~1e-5 of each other in u; the curvatures, which
    # vary along the surface, carry that to ~1e-4 in the SORM values
    _compare(ls, points[0], ours, rel=3e-4)
