"""Optimal design: the 3R optimum agrees with the brute-force sweep; URDF origins move the model."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pinclear.cli import main
from pinclear.decisions.optimize import DesignVariable, design_builder, design_objective, optimize
from pinclear.errors import InvalidParameterError

STUDY_3R = {
    "e_max": 1e-3,
    "seed": 0,
    "samples": 128,
    "verify_samples": 64,
    "sweep_samples": 5000,
    "design": {
        "family": "paper_3r",
        "objective": "gri",
        "region_n": [2, 4, 6],
        "variables": {"t": {"bounds": [0.03, 0.33]}},
    },
}


def test_3r_optimum_agrees_with_the_sweep():
    res = optimize(STUDY_3R, sweep_values=13)
    rows = res.sweep["rows"]
    step = rows[1]["t"] - rows[0]["t"]
    # the sweep (independent batched MC) has its minimum within one grid step of the optimum
    assert abs(res.variables["t"] - res.sweep["best"]["t"]) <= step * 1.01
    # and the optimiser's GRI is far below the sweep's at both ends of the family
    assert res.gri < min(rows[0]["gri"], rows[-1]["gri"]) / 100
    assert res.n_evaluations == res.history.shape[0] > 3


def test_urdf_origin_variable_sets_the_joint_placement():
    study = {
        "robot": "ur5",
        "region": {"type": "points", "points": [[0.4, 0.1, 0.3]]},
        "design": {
            "variables": {"upper": {"joint": "elbow_joint", "origin": "xyz[2]", "bounds": [0.3, 0.5]}}
        },
    }
    var = DesignVariable.from_table("upper", study["design"]["variables"]["upper"])
    mech, _ = design_builder(study, [var])([0.37])
    jid = mech.model.getJointId("elbow_joint")
    assert mech.model.jointPlacements[jid].translation[2] == pytest.approx(0.37)
    # forward kinematics moves by exactly the offset change along the upper arm at q = 0
    mech2, _ = design_builder(study, [var])([0.42])
    q = pin.neutral(mech.model)
    assert np.linalg.norm(mech2.position(q) - mech.position(q)) == pytest.approx(0.05, abs=1e-12)


def test_bad_studies_are_refused(tmp_path, capsys):
    with pytest.raises(InvalidParameterError, match="objective"):
        optimize({**STUDY_3R, "design": {**STUDY_3R["design"], "objective": "fast"}})
    path = tmp_path / "s.toml"
    path.write_text('[design]\nfamily = "paper_3r"\n[design.variables]\nt = { bounds = [0.3, 0.1] }\n')
    assert main(["optimize", str(path)]) == 2
    assert "bounds" in capsys.readouterr().err


BOX_5R = {"type": "box", "lower": [-0.02, 0.14, 0.0], "upper": [0.02, 0.17, 0.001], "n": [3, 3, 1]}
STUDY_5R = {
    "e_max": 3e-4,
    "seed": 0,
    "samples": 128,
    "verify_samples": 64,
    "region": BOX_5R,
    "design": {
        "family": "paper_5r",
        "variables": {
            "L1": {"bounds": [0.08, 0.11]},
            "L2": {"bounds": [0.125, 0.155]},
            "L3": {"bounds": [0.035, 0.095]},
        },
        "equality": [{"coefficients": {"L1": 1, "L2": 1, "L3": 1}, "value": 0.3}],
    },
}
STUDY_CPM = {
    "e_max": 3e-4,
    "seed": 0,
    "samples": 128,
    "verify_samples": 64,
    "region": {"type": "box", "lower": [0.07, 0.07, 0.07], "upper": [0.09, 0.09, 0.09], "n": [2, 2, 2]},
    "design": {
        "family": "paper_cpm",
        "variables": {"l1": {"bounds": [0.05, 0.10]}, "l2": {"bounds": [0.05, 0.10]}},
        "equality": [{"coefficients": {"l1": 1, "l2": 1}, "value": 0.15}],
    },
}


def test_5r_optimum_is_within_one_step_of_the_brute_force_grid():
    res = optimize(STUDY_5R)
    x = res.variables
    assert x["L1"] + x["L2"] + x["L3"] == pytest.approx(0.3, abs=1e-9)
    obj = design_objective(STUDY_5R)
    l1s, l2s = np.linspace(0.08, 0.11, 7), np.linspace(0.125, 0.155, 7)
    grid = np.array([[obj.indices([a, b, 0.3 - a - b])[0] for b in l2s] for a in l1s])
    i, j = np.unravel_index(np.argmin(grid), grid.shape)
    assert abs(x["L1"] - l1s[i]) <= 1.01 * (l1s[1] - l1s[0])
    assert abs(x["L2"] - l2s[j]) <= 1.01 * (l2s[1] - l2s[0])
    # nothing on the grid beats the optimum by more than the grid's own resolution
    assert res.objective <= grid.min() + 1e-3
    # the design evaluated is the 5R with those lengths
    mech, _ = design_objective(STUDY_5R).build([x["L1"], x["L2"], x["L3"]])
    assert mech.mechanism.parameters["L1"] == pytest.approx(x["L1"])


def test_cpm_optimum_is_within_one_step_of_the_brute_force_grid():
    res = optimize(STUDY_CPM)
    x = res.variables
    assert x["l1"] + x["l2"] == pytest.approx(0.15, abs=1e-9)
    obj = design_objective(STUDY_CPM)
    l1s = np.linspace(0.05, 0.10, 11)
    grid = np.array([obj.indices([a, 0.15 - a])[0] for a in l1s])
    assert abs(x["l1"] - l1s[np.argmin(grid)]) <= 1.01 * (l1s[1] - l1s[0])
    assert res.objective <= grid.min() + 1e-9


def test_5r_miw_region_lies_in_the_closed_form_workspace():
    from pinclear.decisions.families import miw_region
    from pinclear.paper.mechanisms import paper_5r, paper_5r_ik

    pts = miw_region(paper_5r(0.12, 0.10, 0.08), 15).points
    assert len(pts) >= 5
    # symmetric about the base's axis x = 0, every point reachable in closed form
    np.testing.assert_allclose(np.sort(pts[:, 0]), np.sort(-pts[:, 0]), atol=1e-12)
    assert all(paper_5r_ik(p[:2], 0.12, 0.10, 0.08) is not None for p in pts)


def test_family_variable_names_are_checked():
    bad = {**STUDY_CPM, "design": {**STUDY_CPM["design"], "variables": {"l1": {"bounds": [0.05, 0.1]}}}}
    with pytest.raises(InvalidParameterError, match="l1"):
        optimize(bad)
