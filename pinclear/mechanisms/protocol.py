"""The Mechanism protocol: what every serial or closed mechanism gives the layers above.

A mechanism turns a pose into a :class:`~pinclear.limit_state.ClearanceLimitState`
(through its :class:`~pinclear.limit_state.LinearErrorModel`), and answers the
workspace questions GRI and GCI need: positioning Jacobian, end-effector position and
inverse kinematics of task-space points. :class:`~pinclear.mechanisms.serial.SerialMechanism`
and :class:`~pinclear.mechanisms.closed.ClosedChainMechanism` implement it; anything
else that does plugs into every command.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from ..clearance import ClearanceSpec
from ..limit_state import ClearanceLimitState

__all__ = ["IkResult", "Mechanism", "Pose"]


@dataclass(frozen=True)
class IkResult:
    """Configurations reaching task-space points.

    Attributes:
        configurations: ``(P, nq)``; rows of failed points hold the last iterate.
        success: ``(P,)`` True where the point was reached within the limits.
        residual: ``(P,)`` final position error in [m].
        points: ``(P, 3)`` the targets in [m].
    """

    configurations: np.ndarray = field(repr=False)
    success: np.ndarray = field(repr=False)
    residual: np.ndarray = field(repr=False)
    points: np.ndarray = field(repr=False)

    @property
    def n_failed(self) -> int:
        """Number of points with no solution."""
        return int(np.count_nonzero(~self.success))

    def failure_message(self, limit: int = 3) -> str:
        """Plain-language summary of the unreachable points."""
        bad = np.flatnonzero(~self.success)
        shown = ", ".join("(" + ", ".join(f"{v:.4g}" for v in self.points[k]) + ")" for k in bad[:limit])
        more = f" and {bad.size - limit} more" if bad.size > limit else ""
        return (
            f"{bad.size} of {self.success.size} workspace points have no inverse-kinematics "
            f"solution within the joint limits: {shown}{more} [m]"
        )


@dataclass(frozen=True)
class Pose:
    """A configuration resolved from what a user typed, with what reports should say.

    Attributes:
        q: The full configuration ``(nq,)`` (assembled, for closed chains).
        info: Plain facts for reports and ``--json`` (robot, frame, warnings, ...).
    """

    q: np.ndarray = field(repr=False)
    info: dict = field(default_factory=dict)


@runtime_checkable
class Mechanism(Protocol):
    """What a mechanism provides to the limit-state, workspace and CLI layers.

    Attributes:
        name: Name for reports.
        frame: End-effector frame name.
        clearance: Clearance spec (None: the paper's values).
        e_max: Admissible error in [m] (or [rad]).
        component: ``"translation"`` or ``"rotation"``.
    """

    name: str
    clearance: ClearanceSpec | None
    e_max: float
    component: str

    @property
    def frame(self) -> str: ...

    def pose(self, values: Sequence[float] | None = None) -> Pose: ...

    def limit_state_at(self, q) -> ClearanceLimitState: ...

    def near_singular(self, q) -> bool: ...

    def positioning_jacobian(self, q) -> np.ndarray: ...

    def position(self, q) -> np.ndarray: ...

    def configurations(self, points: np.ndarray, q_seed=None) -> IkResult: ...
