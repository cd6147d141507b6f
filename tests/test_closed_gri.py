"""GRI and GCI of closed chains through the workspace API and ``pinclear gri``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pinclear.cli import main
from pinclear.errors import BadRegionError
from pinclear.mechanisms import load_mechanism
from pinclear.mechanisms.closed import load_closed_chain
from pinclear.mechanisms.closed.mechanism import ClosedChainMechanism
from pinclear.reliability.mc import monte_carlo
from pinclear.workspace import Box, Sphere
from pinclear.workspace.indices import workspace_gri

BOX_5R = Box((-0.02, 0.14, 0.0), (0.02, 0.17, 1e-3), n=(3, 3, 1))


def closed_pose_limit_state(name, values, **kw):
    """``(limit_state, info)`` of a closed chain at ``values``, through the public API."""
    mech = load_mechanism(name, **kw)
    pose = mech.pose(values)
    return mech.limit_state_at(pose.q), pose.info


def test_5r_gri_is_the_weighted_mean_of_pointwise_pf():
    """Each point solved independently through the pf path (IK + closure map) with the
    same seed gives the same counts; GRI is their weighted mean."""
    mech = ClosedChainMechanism(load_closed_chain("paper_5r"), e_max=2e-4)
    res = workspace_gri(mech, BOX_5R, method="mc", n_samples=5000, seed=3, dtype=np.float64)
    quad = BOX_5R.quadrature()
    pfs = []
    for p in quad.points:
        ls, info = closed_pose_limit_state("paper_5r", {"point": p[:2]}, e_max=2e-4)
        assert not info["near_singular"]
        pfs.append(monte_carlo(ls, n_samples=5000, seed=3).p_f)
    expect = float(np.sum(quad.weights * np.array(pfs)) / np.sum(quad.weights))
    assert res.gri == pytest.approx(expect, rel=1e-12, abs=1e-15)
    assert 0.0 < res.gci < 1.0


def test_cpm_gci_is_one():
    mech = ClosedChainMechanism(load_closed_chain("paper_cpm"), e_max=2e-4)
    res = workspace_gri(mech, Box((0.07, 0.07, 0.07), (0.09, 0.09, 0.09), n=2), method="mc", n_samples=2000)
    assert res.gci == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(res.dexterity, 1.0, atol=1e-12)


def test_planar_mechanism_refuses_a_3d_region():
    mech = ClosedChainMechanism(load_closed_chain("paper_5r"))
    with pytest.raises(BadRegionError, match="single z layer"):
        workspace_gri(mech, Sphere((0.0, 0.15, 0.0), 0.02), method="mc", n_samples=100)


def test_cli_gri_on_closed_chains(capsys):
    box = "--box=-0.02,0.14,0,0.02,0.17,0.001"
    assert (
        main(
            [
                "gri",
                "paper_5r",
                box,
                "--n",
                "3,3,1",
                "--samples",
                "3000",
                "--e-max",
                "2e-4",
                "--json",
                "--quiet",
            ]
        )
        == 0
    )
    closure = json.loads(capsys.readouterr().out)
    assert 0.0 < closure["gri"] < 1.0 and closure["robot"] == "paper_5r"
    assert (
        main(
            [
                "gri",
                "paper_5r",
                box,
                "--n",
                "3,3,1",
                "--samples",
                "3000",
                "--e-max",
                "2e-4",
                "--rule",
                "paper",
                "--json",
                "--quiet",
            ]
        )
        == 0
    )
    paper = json.loads(capsys.readouterr().out)
    assert 0.0 <= paper["gri"] <= 1.0
    # unreachable region: a clear error that says how many points failed
    assert (
        main(
            [
                "gri",
                "paper_5r",
                "--box=0.5,0.5,0,0.6,0.6,0.001",
                "--n",
                "2,2,1",
                "--samples",
                "100",
                "--quiet",
            ]
        )
        == 2
    )
    assert "no inverse-kinematics solution" in capsys.readouterr().err
