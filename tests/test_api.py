"""Calling pinclear from existing Pinocchio code, and the public surface."""

from __future__ import annotations

import math

import pinocchio as pin

import pinclear
import pinclear.paper


def test_failure_probability_takes_plain_pinocchio_objects():
    model = pin.buildModelFromXML(pinclear.paper.paper_3r_urdf())
    data = model.createData()
    fid = model.getFrameId("ee")
    by_name = pinclear.failure_probability(model, data, [0.3, -1.0, -1.2], "ee", n_samples=20_000, seed=2)
    by_id = pinclear.failure_probability(model, data, [0.3, -1.0, -1.2], fid, n_samples=20_000, seed=2)
    assert by_name.p_f == by_id.p_f and 0 < by_name.p_f < 1
    assert by_name.clearance == pinclear.ClearanceSpec()
    # a larger e_max can only lower p_f on the same samples
    looser = pinclear.failure_probability(
        model, data, [0.3, -1.0, -1.2], "ee", e_max=1.5e-3, n_samples=20_000, seed=2
    )
    assert looser.p_f <= by_name.p_f


def test_all_is_sorted_and_complete():
    from pinclear import clearance, errors, limit_state
    from pinclear.mechanisms.serial import propagation

    assert list(pinclear.__all__) == sorted(pinclear.__all__)
    for name in pinclear.__all__:
        assert hasattr(pinclear, name), name
    # every error class, and the core modules' entry points, are exported at the top
    for module in (errors, propagation):
        missing = (
            set(module.__all__)
            - set(pinclear.__all__)
            - {
                "ClearanceFrame",
                "configuration",
                "frame_id",
                "perturbed_placements",
                "frame_position_jacobian",
                "exp6_batch",
                "to_paper_order",
            }
        )
        assert not missing, (module.__name__, missing)
    for name in ("ClearanceSpec", "JointClearance", "load_clearance_toml"):
        assert name in clearance.__all__ and name in pinclear.__all__
    from pinclear.mechanisms import serial

    assert "ClearanceLimitState" in limit_state.__all__ and "ClearanceLimitState" in pinclear.__all__
    assert "clearance_limit_state" in serial.__all__ and "clearance_limit_state" in pinclear.__all__


def test_result_to_dict_is_json_ready():
    import json

    model = pin.buildModelFromXML(pinclear.paper.paper_3r_urdf())
    res = pinclear.failure_probability(
        model, model.createData(), [0.3, -1.0, -1.2], "ee", n_samples=5000, seed=1
    )
    d = json.loads(json.dumps(res.to_dict()))
    assert d["p_f"] == res.p_f and d["n_samples"] == 5000
    assert math.isclose(d["clearance"]["default"]["beta_xy_deg"], 0.1)
