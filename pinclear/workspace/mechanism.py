"""What GRI needs from a mechanism, and the adapter for serial Pinocchio models.

:func:`pinclear.indices.workspace_gri` works with any object that provides the
:class:`Mechanism` methods, so closed-chain mechanisms plug in by implementing them;
:class:`SerialMechanism` builds them from ``(model, frame, clearance)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
import pinocchio as pin

from ..clearance import ClearanceSpec
from ..limit_state import ClearanceLimitState, LinearErrorModel, check_e_max
from ..propagation import clearance_joints, configuration, error_map, frame_id
from .ik import IkOptions, IkResult, solve_positions
from .weights import positioning_jacobian

__all__ = ["Mechanism", "SerialMechanism"]


@runtime_checkable
class Mechanism(Protocol):
    """The interface GRI and GCI evaluation needs.

    ``limit_state_at(q)`` returns the linear limit state at configuration ``q``,
    ``positioning_jacobian(q)`` the ``(3, n)`` Jacobian whose condition number gives
    the dexterity, ``position(q)`` the end-effector position [m], and
    ``configurations(points)`` an :class:`~pinclear.workspace.ik.IkResult` for
    task-space points.
    """

    name: str

    def limit_state_at(self, q) -> ClearanceLimitState: ...

    def positioning_jacobian(self, q) -> np.ndarray: ...

    def position(self, q) -> np.ndarray: ...

    def configurations(self, points: np.ndarray, q_seed=None) -> IkResult: ...


@dataclass(frozen=True)
class SerialMechanism:
    """A serial arm given by Pinocchio's own objects.

    Attributes:
        model: The Pinocchio model.
        frame: End-effector frame name or index.
        clearance: Clearance spec (default: the paper's values).
        e_max: Admissible error in [m] (or [rad] for rotation).
        component: ``"translation"`` or ``"rotation"``.
        ik: Settings of the inverse kinematics.
        name: Name for reports.
    """

    model: pin.Model = field(repr=False)
    frame: str | int = "ee"
    clearance: ClearanceSpec | None = None
    e_max: float = 1e-3
    component: str = "translation"
    ik: IkOptions = field(default_factory=IkOptions)
    name: str = "serial"

    def __post_init__(self) -> None:
        fid = frame_id(self.model, self.frame)
        object.__setattr__(self, "e_max", check_e_max(self.e_max))
        object.__setattr__(self, "_data", self.model.createData())
        # what serial_error_model recomputes at every pose, computed once
        spec = self.clearance or ClearanceSpec()
        include = [n for n in spec.joints if self.model.existJointName(n)]
        joints = clearance_joints(self.model, fid, include=include)
        object.__setattr__(self, "_fid", fid)
        object.__setattr__(self, "_joints", joints)
        object.__setattr__(self, "_resolved", spec.resolve([j.name for j in joints]))
        note = f"serial chain to frame {self.model.frames[fid].name!r}"
        object.__setattr__(self, "_note", note)
        if self.component not in ("translation", "rotation"):
            ClearanceLimitState(LinearErrorModel(np.zeros((6, 6 * len(joints))), self._resolved),
                                e_max=self.e_max, component=self.component)

    @property
    def data(self) -> pin.Data:
        """The mechanism's own ``pin.Data`` (overwritten by every call)."""
        return self._data  # type: ignore[attr-defined]

    def limit_state_at(self, q) -> ClearanceLimitState:
        """The limit state at ``q`` (same as :func:`pinclear.clearance_limit_state`)."""
        matrix = error_map(self.model, self.data, q, self._fid, joints=self._joints)
        lem = LinearErrorModel(matrix=matrix, clearances=self._resolved, note=self._note)
        return ClearanceLimitState(lem, e_max=self.e_max, component=self.component)

    def limit_states(self, qs: Sequence) -> list[ClearanceLimitState]:
        """Limit states at each configuration of ``qs``."""
        return [self.limit_state_at(q) for q in qs]

    def positioning_jacobian(self, q) -> np.ndarray:
        """``(3, nv)`` positioning Jacobian at ``q`` (base axes)."""
        return positioning_jacobian(self.model, self.data, q, self.frame)

    def position(self, q) -> np.ndarray:
        """End-effector position at ``q`` in [m]."""
        fid = frame_id(self.model, self.frame)
        pin.framesForwardKinematics(self.model, self.data, configuration(self.model, q))
        return self.data.oMf[fid].translation.copy()

    def configurations(self, points: np.ndarray, q_seed=None) -> IkResult:
        """Inverse kinematics of ``points`` (see :func:`~pinclear.workspace.ik.solve_positions`)."""
        return solve_positions(self.model, self.data, self.frame, points, q_seed=q_seed,
                               options=self.ik)
