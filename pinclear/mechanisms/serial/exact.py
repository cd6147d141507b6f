"""Exact (nonlinear) clearance errors of a serial arm, and its nonlinear limit state.

The clearance displacements ``exp(de_j)`` are inserted at each clearance frame and the
chain recomposed
(:func:`pinclear.mechanisms.serial.propagation.exact_errors`, vectorised), and the
nonlinear limit state they give (:meth:`SerialMechanism.limit_state_at` with
``model="nonlinear"``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ...limit_state import NonlinearLimitState
from .propagation import exact_errors

if TYPE_CHECKING:
    from ..second_order import SecondOrder

__all__ = ["SerialExactErrors", "serial_nonlinear_limit_state"]


@dataclass(frozen=True)
class SerialExactErrors:
    """``u -> (N, 6)`` exact errors of a serial arm at ``q`` (the composed displacements)."""

    mechanism: Any = field(repr=False)  # the SerialMechanism
    q: np.ndarray = field(repr=False)

    def __call__(self, u: np.ndarray) -> np.ndarray:
        mech = self.mechanism
        screws = mech.chain.clearances.screws(u)
        return exact_errors(
            mech.model, mech.data, self.q, mech.chain.frame_id, screws, joints=mech.chain.joints
        )

    def from_screws(self, y: np.ndarray) -> np.ndarray:
        """The same from the screw vector ``y`` (actuator columns, if any, unused as above)."""
        mech = self.mechanism
        n = len(mech.chain.joints)
        screws = np.asarray(y, dtype=float)[:, : 6 * n].reshape(-1, n, 6)
        return exact_errors(
            mech.model, mech.data, self.q, mech.chain.frame_id, screws, joints=mech.chain.joints
        )

    def second_order(self) -> SecondOrder:
        """Exact first and second derivatives of the error in the screws at ``y = 0``
        (:func:`~pinclear.mechanisms.second_order.serial_second_order`; ``d = 6n``)."""
        from ..second_order import serial_second_order

        mech = self.mechanism
        return serial_second_order(
            mech.model, mech.model.createData(), self.q, mech.chain.frame_id, mech.chain.joints
        )


@dataclass(frozen=True)
class _PaddedHessians:
    """``() -> (6, d, d)``: a serial arm's exact Hessians, zero in the actuator columns
    (:meth:`SerialExactErrors.from_screws` does not use them); picklable."""

    backend: SerialExactErrors = field(repr=False)
    d: int

    def __call__(self) -> np.ndarray:
        h = self.backend.second_order().hessians
        out = np.zeros((6, self.d, self.d))
        out[:, : h.shape[1], : h.shape[2]] = h
        return out


def serial_nonlinear_limit_state(mechanism: Any, q) -> NonlinearLimitState:
    """The exact-kinematics limit state of a serial arm at configuration ``q``."""
    q = np.asarray(q, dtype=float)
    linear = mechanism.linear_limit_state(q)
    backend = SerialExactErrors(mechanism, q.copy())
    return NonlinearLimitState(
        linear=linear,
        backend=backend,
        screw_backend=backend.from_screws,
        exact_hessians=_PaddedHessians(
            backend, 6 * linear.clearances.n_joints + len(linear.clearances.actuated_names)
        ),
        note=f"exact composition of the clearance displacements, serial chain {mechanism.name!r}",
    )
