"""The D-H to URDF generator against the paper's tables and an independent D-H chain."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from pinclear.errors import InvalidParameterError
from pinclear.mechanisms.dh import DHRow, dh_urdf
from pinclear.paper.models import paper_3r_rows, paper_3r_urdf

ROOT = Path(__file__).resolve().parents[1]


def test_committed_paper_3r_urdf_is_the_generator_output():
    assert (ROOT / "urdf" / "paper_3r.urdf").read_text() == paper_3r_urdf()


def _craig_fk(a2, d3, d4, q):
    """Forward kinematics of Table 1 written from the modified D-H definition."""

    def t(alpha, a, d, theta):
        ca, sa, ct, st = math.cos(alpha), math.sin(alpha), math.cos(theta), math.sin(theta)
        return np.array(
            [[ct, -st, 0, a], [st * ca, ct * ca, -sa, -sa * d], [st * sa, ct * sa, ca, ca * d], [0, 0, 0, 1]]
        )

    h = -math.pi / 2
    return t(0, 0, 0, q[0]) @ t(h, 0, 0, q[1]) @ t(0, a2, d3, q[2]) @ t(h, 0, d4, 0.0)


@pytest.mark.parametrize("lengths", [(0.15, 0.01, 0.10), (0.07, 0.0, 0.18), (0.2, 0.03, 0.05)])
def test_generated_3r_matches_craig_dh_kinematics(lengths):
    model = pin.buildModelFromXML(paper_3r_urdf(*lengths))
    data = model.createData()
    fid = model.getFrameId("ee")
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(-2, 2, 3)
        pin.framesForwardKinematics(model, data, q)
        np.testing.assert_allclose(data.oMf[fid].homogeneous, _craig_fk(*lengths, q), atol=1e-12)


def test_paper_3r_limits_are_the_papers():
    model = pin.buildModelFromXML(paper_3r_urdf())
    np.testing.assert_allclose(np.degrees(model.lowerPositionLimit), [-100, -90, -90])
    np.testing.assert_allclose(np.degrees(model.upperPositionLimit), [90, 45, 90])
    assert [model.names[i] for i in range(1, 4)] == ["joint1", "joint2", "joint3"]


def test_bad_dh_input_is_rejected_with_a_clear_message():
    with pytest.raises(InvalidParameterError, match="valid types"):
        DHRow(0, 0, 0, joint="ball")
    with pytest.raises(InvalidParameterError, match="finite"):
        DHRow(float("nan"), 0, 0)
    with pytest.raises(InvalidParameterError, match="lower limit"):
        DHRow(0, 0, 0, lower=1.0, upper=0.0)
    with pytest.raises(InvalidParameterError, match="a2"):
        paper_3r_rows(a2=-0.1)
    with pytest.raises(InvalidParameterError, match="at least one joint"):
        dh_urdf([DHRow(0, 0, 0, joint="fixed")], name="x")
