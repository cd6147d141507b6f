"""GRI, sweeps and paper studies on the nonlinear model with the control variate (``mc-cv``).

Truths: each pose's own control-variate estimate on the same seed (the GRI is their
weighted mean, chunked or not), plain Monte Carlo on the exact kinematics within the
combined error, and the refusals that name what is valid.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from pinclear.cli import main
from pinclear.errors import ReliabilityError
from pinclear.execution import Execution
from pinclear.mechanisms import load_mechanism
from pinclear.mechanisms.nonlinear import with_model
from pinclear.reliability import estimate
from pinclear.reliability.control_variate import control_variate_pf
from pinclear.workspace.indices import gri, workspace_gri
from pinclear.workspace.regions import PointSet

POINTS = np.array([[0.03, 0.12, 0.0], [-0.02, 0.14, 0.0], [0.02, 0.15, 0.0]])


@pytest.fixture(scope="module")
def nonlinear_5r():
    return with_model(load_mechanism("paper_5r", e_max=1.2e-3), "nonlinear")


def test_gri_mc_cv_is_the_weighted_mean_of_the_poses_estimates(nonlinear_5r):
    res = workspace_gri(
        nonlinear_5r, PointSet(POINTS), method="mc-cv", n_samples=8192, seed=3, with_gci=False
    )
    states = [nonlinear_5r.limit_state_at(q) for q in res.configurations]
    own = [control_variate_pf(ls, n_samples=8192, seed=3) for ls in states]
    np.testing.assert_array_equal(res.p_f, [r.p_f for r in own])
    np.testing.assert_array_equal(res.p_f_std_error, [r.std_error for r in own])
    w = res.weights / res.weights.sum()
    assert res.gri == pytest.approx(float(w @ res.p_f), rel=1e-12)
    assert res.method == "mc-cv"
    chunked = workspace_gri(
        nonlinear_5r,
        PointSet(POINTS),
        method="mc-cv",
        n_samples=8192,
        seed=3,
        with_gci=False,
        execution=Execution(chunk_size=2),
    )
    np.testing.assert_array_equal(chunked.p_f, res.p_f)


def test_gri_mc_cv_agrees_with_plain_nonlinear_monte_carlo(nonlinear_5r):
    pts = PointSet(POINTS[:1])
    cv = workspace_gri(nonlinear_5r, pts, method="mc-cv", seed=0, with_gci=False)  # 100 000 pairs
    state = nonlinear_5r.limit_state_at(cv.configurations[0])
    mc = estimate(state, "mc", n_samples=120_000, seed=11)
    assert abs(cv.gri - mc.p_f) < 4.0 * math.hypot(cv.std_error, mc.std_error)
    assert cv.std_error < mc.std_error  # from ~5300 exact evaluations, not 120 000


def test_gri_mc_cv_needs_paired_limit_states():
    mech = load_mechanism("paper_5r", e_max=1.2e-3)
    states = [mech.limit_state_at(mech.pose({"point": [0.03, 0.12]}).q)]
    with pytest.raises(ReliabilityError, match="NonlinearLimitState"):
        gri(states, [1.0], method="mc-cv", n_samples=4096)
    with pytest.raises(ReliabilityError, match="not a reliability method; valid: .*'mc-cv'"):
        gri(states, [1.0], method="mc-xx")


def test_cli_gri_and_sweep_take_mc_cv_with_the_nonlinear_model(tmp_path, capsys):
    points = tmp_path / "points.csv"
    np.savetxt(points, POINTS[:2], delimiter=",")
    argv = ["gri", "paper_5r", "--points", str(points), "--e-max", "1.2e-3", "--samples", "4096"]
    assert main([*argv, "--model", "nonlinear", "--method", "mc-cv", "--json", "--arrays"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["method"] == "mc-cv" and len(out["p_f"]) == 2 and 0.0 < out["gri"] < 1.0
    assert main([*argv, "--method", "mc-cv"]) == 2  # the linear model: refused, says how
    err = capsys.readouterr().err
    assert "--model nonlinear" in err and "take a linear method: mc, form, sorm, is, exact" in err
    assert main(["sweep", "examples/studies/paper_3r_sweep.toml", "--method", "mc-cv"]) == 2
    assert "--model nonlinear" in capsys.readouterr().err


def test_paper_studies_take_mc_cv_with_the_nonlinear_model(tmp_path, capsys):
    from pinclear.paper.studies.common import pf_over

    mech = load_mechanism("paper_5r", e_max=1.2e-3)
    qs = [mech.pose({"point": list(p[:2])}).q for p in POINTS[:2]]
    p, se = pf_over(
        mech.mechanism,
        qs,
        rule="closure",
        samples=4096,
        seed=2,
        method="mc-cv",
        e_max=1.2e-3,
        model="nonlinear",
    )
    nl = with_model(mech, "nonlinear")
    own = [control_variate_pf(nl.limit_state_at(q), n_samples=4096, seed=2) for q in qs]
    np.testing.assert_array_equal(p, [r.p_f for r in own])
    np.testing.assert_array_equal(se, [r.std_error for r in own])
    out = ["--out", str(tmp_path / "study")]
    assert main(["paper", "5r", "--quick", *out, "--method", "mc-cv"]) == 2  # the linear model: refused
    assert "add --model nonlinear" in capsys.readouterr().err
    assert main(["paper", "5r", "--quick", *out, "--model", "nonlinear", "--method", "is"]) == 2
    assert "take a nonlinear method: mc, mc-cv" in capsys.readouterr().err
    assert not (tmp_path / "study").exists()  # nothing written for a refused run
