"""The paper's readings as parameters: Eq. 18 branches, torus placement, 5R base, CPM sliders.

Truths: the paper's text (section 4.1-4.3) transcribed here, closed-form geometry of
the five-bar, and the joint list of the generated CPM model.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pinclear.errors import BadRegionError, InvalidParameterError
from pinclear.paper.mechanisms import paper_5r, paper_5r_ik
from pinclear.paper.readings import (
    CPM_SLIDERS,
    cpm_clearance,
    reading_names,
    reading_spec,
    torus_height,
)
from pinclear.paper.torus import paper_3r_torus, paper_3r_torus_parameters


@pytest.mark.parametrize(
    ("a2", "d4", "reading", "expected"),
    [
        (0.15, 0.10, "a2>=d4", (0.10 / 4, 0.15)),  # a2 > d4: first branch under a2>=d4
        (0.15, 0.10, "a2<=d4", (0.15 / 4, 0.10 + 0.15 / 2)),  # ... second under a2<=d4
        (0.08, 0.17, "a2>=d4", (0.08 / 4, 0.17 + 0.08 / 2)),
        (0.08, 0.17, "a2<=d4", (0.17 / 4, 0.08)),
        (0.125, 0.125, "a2>=d4", (0.125 / 4, 0.125)),  # a2 = d4: both readings agree
        (0.125, 0.125, "a2<=d4", (0.125 / 4, 0.125)),
    ],
)
def test_eq18_branches_as_printed(a2, d4, reading, expected):
    assert paper_3r_torus_parameters(a2, d4, reading=reading) == pytest.approx(expected)


def test_paper_t_lies_just_past_the_switch():
    """t = 0.1768 gives a2 = 0.12502 > d4 = 0.12498: the two readings differ there."""
    a2 = 0.1768 / math.sqrt(2.0)
    d4 = 0.25 - a2
    assert a2 > d4
    assert paper_3r_torus_parameters(a2, d4, reading="a2>=d4")[1] == pytest.approx(a2)
    assert paper_3r_torus_parameters(a2, d4, reading="a2<=d4")[1] == pytest.approx(d4 + a2 / 2)


def test_bad_torus_reading_and_placement():
    with pytest.raises(BadRegionError, match=r"reading='a2<d4'.*a2>=d4"):
        paper_3r_torus_parameters(0.1, 0.1, reading="a2<d4")
    with pytest.raises(InvalidParameterError, match="torus placement"):
        torus_height(0.15, 0.1, "above")
    t = paper_3r_torus(0.15, 0.10, z_w=0.02)
    assert t.center == (0.0, 0.0, 0.02)


def test_usable_mid_height_is_inside_the_reach_band():
    # nominal arm: reachable heights at c_w = a2 = 0.15 straddle z = 0 (Fig. 4b's plane)
    z = torus_height(0.15, 0.10, "usable-mid")
    assert abs(z) < 0.02
    assert torus_height(0.15, 0.10, "z0") == 0.0


@pytest.mark.parametrize(("oa", "half"), [("L3", 0.08), ("L3/2", 0.04)])
def test_5r_base_reading_places_the_actuators(oa, half):
    mech = paper_5r(0.12, 0.10, 0.08, oa=oa)
    import pinocchio as pin

    data = mech.model.createData()
    pin.forwardKinematics(mech.model, data, mech.q_reference)
    xs = sorted(float(data.oMi[mech.model.getJointId(n)].translation[0]) for n in mech.active)
    assert xs == pytest.approx([-half, half], abs=1e-12)
    # closed-form IK under the same reading reaches the same point from both bases
    q = paper_5r_ik((0.0, 0.15), 0.12, 0.10, 0.08, oa=oa)
    b1 = np.array([half + 0.12 * math.cos(q[0]), 0.12 * math.sin(q[0])])
    assert np.hypot(*(b1 - [0.0, 0.15])) == pytest.approx(0.10)
    with pytest.raises(InvalidParameterError, match="oa='L3/3'"):
        paper_5r(oa="L3/3")


def test_5r_l3_015_buildable_only_with_half_base():
    """L1 + L2 = L3 = 0.15: with |O A_i| = L3 the legs cannot meet above the base."""
    from pinclear.errors import ClosedChainError

    with pytest.raises(ClosedChainError):
        paper_5r(0.075, 0.075, 0.15)
    assert paper_5r(0.075, 0.075, 0.15, oa="L3/2").parameters["OA"] == pytest.approx(0.075)


def test_cpm_slider_reading_adds_slider_clearance():
    from pinclear.mechanisms.closed.propagation import closed_clearance_joints
    from pinclear.paper.mechanisms import paper_cpm

    mech = paper_cpm()
    none = {cj.name for cj in closed_clearance_joints(mech, cpm_clearance(reading_spec(), "none"))}
    paper = {cj.name for cj in closed_clearance_joints(mech, cpm_clearance(reading_spec(), "paper"))}
    assert not none & set(CPM_SLIDERS)
    assert paper - none == set(CPM_SLIDERS)
    spec = cpm_clearance(reading_spec(cov=0.5, xi="per_joint", sigma_q=5e-5), "paper")
    assert spec.sigma_q == 5e-5 and spec.xi == "per_joint"
    assert spec.joints["chain1_slider"].beta_z == pytest.approx(math.radians(0.05))


def test_reading_names_lists_defaults_first():
    names = reading_names()
    assert names["xi"][0] == "independent" and names["torus_branch"][0] == "a2>=d4"
    assert names["5r_base"][0] == "L3" and names["cpm_sliders"][0] == "none"


def test_readings_study_is_registered():
    import importlib

    from pinclear.cli.paper import STUDIES

    assert callable(importlib.import_module(f"pinclear.paper.studies.{STUDIES['readings']}").run)
