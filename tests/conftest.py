"""Shared fixtures: robots loaded once per session."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pinclear.mechanisms.robots import load_robot


@pytest.fixture(scope="session")
def robot_3r():
    return load_robot("paper_3r")


@pytest.fixture(scope="session")
def robot_ur5():
    return load_robot("ur5")


@pytest.fixture(scope="session")
def robot_panda():
    return load_robot("panda")


@pytest.fixture(scope="session")
def arms(robot_3r, robot_ur5, robot_panda):
    """(robot, end-effector frame) for the three serial arms every test must cover."""
    return [(robot_3r, "ee"), (robot_ur5, "tool0"), (robot_panda, "panda_hand_tcp")]


def random_q(model: pin.Model, rng: np.random.Generator) -> np.ndarray:
    """A random configuration within the joint limits."""
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    return lo + (hi - lo) * rng.random(model.nq)
