"""Loading URDF files and example-robot-data robots."""

from __future__ import annotations

import pytest

from pinclear.errors import NotSerialError, UnknownJointError, UnknownRobotError, UrdfError
from pinclear.mechanisms.robots import known_robot_names, load_robot


def test_short_names_load_example_robot_data(robot_ur5, robot_panda):
    assert robot_ur5.model.nq == 6 and robot_ur5.urdf_path.name == "ur5_robot.urdf"
    # the Panda's two finger joints are locked
    assert robot_panda.model.nq == 7
    assert set(robot_panda.locked_joints) == {"panda_finger_joint1", "panda_finger_joint2"}
    assert robot_ur5.default_frame == "tool0" and robot_ur5.model.existFrame("tool0")
    assert {"ur5", "panda", "paper_3r"} <= set(known_robot_names())


def test_unknown_name_lists_the_known_ones():
    with pytest.raises(UnknownRobotError, match="known names are .*'panda'"):
        load_robot("no_such_robot")


def test_missing_and_malformed_urdf(tmp_path):
    with pytest.raises(UrdfError, match="does not exist"):
        load_robot(tmp_path / "missing.urdf")
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'/><joint name='j' type='revolute'>")
    with pytest.raises(UrdfError, match="not well-formed XML"):
        load_robot(bad)
    # well-formed XML that is not a valid URDF (a joint without its links)
    invalid = tmp_path / "invalid.urdf"
    invalid.write_text(
        "<robot name='x'><link name='a'/><joint name='j' type='continuous'>"
        "<parent link='a'/><child link='b'/></joint></robot>"
    )
    with pytest.raises(UrdfError, match="does not parse"):
        load_robot(invalid)
    notrobot = tmp_path / "other.urdf"
    notrobot.write_text("<model/>")
    with pytest.raises(UrdfError, match="needs <robot>"):
        load_robot(notrobot)


def test_closed_chain_names_are_refused_by_the_serial_loader():
    with pytest.raises(NotSerialError, match="closed-chain"):
        load_robot("paper_5r")


def test_locking_an_unknown_joint_lists_valid_joints():
    with pytest.raises(UnknownJointError, match="shoulder_pan_joint"):
        load_robot("ur5", lock_joints=["elbow"])


def test_closed_chain_urdf_is_refused_by_the_serial_loader(tmp_path):
    from pinclear.paper.models import paper_3r_urdf

    urdf = tmp_path / "loop.urdf"
    urdf.write_text(paper_3r_urdf())
    (tmp_path / "loop.mechanism.toml").write_text("# closures\n")
    with pytest.raises(NotSerialError, match="closed-chain"):
        load_robot(urdf)


def test_visual_model_resolves_meshes(robot_ur5, robot_3r):
    geom = robot_ur5.visual_model()
    assert geom is not None and geom.ngeoms > 0
    assert robot_3r.visual_model() is None
