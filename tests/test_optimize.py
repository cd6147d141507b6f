"""Optimal design: the 3R optimum agrees with the brute-force sweep; URDF origins move the model."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pinclear.cli import main
from pinclear.decisions.optimize import DesignVariable, design_builder, optimize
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
