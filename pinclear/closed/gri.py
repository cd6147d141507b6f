"""Closed chains as GRI mechanisms: the :class:`~pinclear.workspace.Mechanism` protocol.

:func:`pinclear.indices.workspace_gri` (and ``pinclear gri``) need four things of a
mechanism: the limit state at a configuration, the positioning Jacobian (for the
dexterity and GCI), the end-effector position, and configurations for task-space
points. :class:`ClosedChainMechanism` provides them for any :class:`ClosedChain`
with loop closure (assembly by Newton on all joints) as the inverse kinematics.

Planar mechanisms (a 2-D task such as the 5R's ``(x, y)``) average over the region's
projection on the task plane: region points must then share one value of the
non-task coordinates (e.g. a box with a single layer in ``z``), otherwise a
volume-weighted average would weight the plane unevenly; anything else is refused.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from ..clearance import ClearanceSpec
from ..errors import BadRegionError, ClosedChainError, InvalidParameterError
from ..limit_state import check_e_max
from ..workspace.ik import IkResult
from .assembly import ee_position, inverse_kinematics, positioning_jacobian
from .mechanism import ClosedChain
from .propagation import RULES, closed_limit_state

__all__ = ["ClosedChainMechanism"]


@dataclass(frozen=True)
class ClosedChainMechanism:
    """A closed-chain mechanism seen by the workspace and global-index code.

    Attributes:
        mechanism: The closed chain (:func:`pinclear.closed.load_mechanism`).
        clearance: Clearance spec (default: the paper's values; passive joints get no
            axial clearance).
        e_max: Admissible error in [m] (or [rad]).
        component: ``"translation"`` or ``"rotation"``.
        rule: Propagation rule, ``"closure"`` (default) or ``"paper"``.
        name: Name for reports (default: the mechanism's).
    """

    mechanism: ClosedChain = field(repr=False)
    clearance: ClearanceSpec | None = None
    e_max: float = 1e-3
    component: str = "translation"
    rule: str = "closure"
    name: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "e_max", check_e_max(self.e_max))
        if self.rule not in RULES:
            raise InvalidParameterError(f'rule="{self.rule}" is not a propagation rule; '
                                        f"valid: {list(RULES)}")
        if not self.name:
            object.__setattr__(self, "name", self.mechanism.name)
        object.__setattr__(self, "_data", self.mechanism.data())
        object.__setattr__(self, "_near_singular", [0])

    @property
    def frame(self) -> str:
        """The end-effector frame name."""
        return self.mechanism.ee_frame

    @property
    def n_near_singular(self) -> int:
        """How many limit states so far were built near a type II singularity."""
        return self._near_singular[0]  # type: ignore[attr-defined]

    def limit_state_at(self, q):
        """Limit state at an assembled configuration ``q`` (near-singular poses counted)."""
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", RuntimeWarning)
            ls = closed_limit_state(self.mechanism, self._data, np.asarray(q, float),  # type: ignore[attr-defined]
                                    self.clearance, e_max=self.e_max, component=self.component,
                                    rule=self.rule)
        if any(issubclass(w.category, RuntimeWarning) for w in caught):
            self._near_singular[0] += 1  # type: ignore[attr-defined]
        return ls

    def positioning_jacobian(self, q) -> np.ndarray:
        """``(n_task, n_active)`` closed-chain positioning Jacobian at ``q``."""
        jac, _ = positioning_jacobian(self.mechanism, self._data, np.asarray(q, float))  # type: ignore[attr-defined]
        return jac

    def position(self, q) -> np.ndarray:
        """End-effector position at ``q`` in [m]."""
        return ee_position(self.mechanism, self._data, np.asarray(q, float))  # type: ignore[attr-defined]

    def configurations(self, points: np.ndarray, q_seed=None) -> IkResult:
        """Assembled configurations reaching ``points`` ``(P, 3)`` (task coordinates).

        Each point starts from the solution of the nearest solved point (one working
        and assembly mode throughout), then from ``q_seed`` / the reference.

        Raises:
            BadRegionError: a planar mechanism given points that do not share their
                non-task coordinates.
        """
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        task = list(self.mechanism.task)
        other = [k for k in range(3) if k not in task]
        if other and pts.shape[0] > 1 and np.ptp(pts[:, other], axis=0).max() > 1e-12:
            names = "".join("xyz"[k] for k in other)
            raise BadRegionError(
                f'mechanism "{self.name}" has a {len(task)}-D task '
                f"({''.join('xyz'[k] for k in task)}); region points must share one {names} "
                f"value (e.g. a box with a single {names} layer: --n kx,ky,1), got a spread of "
                f"{np.ptp(pts[:, other], axis=0).max():.3g} m")
        mech = self.mechanism
        reference = np.array(mech.q_reference if q_seed is None else q_seed, dtype=float)
        qs = np.tile(reference, (len(pts), 1))
        ok = np.zeros(len(pts), dtype=bool)
        residual = np.full(len(pts), np.inf)
        solved: list[int] = []
        for k, p in enumerate(pts):
            seeds = []
            if solved:
                near = min(solved, key=lambda i: float(np.sum((pts[i, task] - p[task]) ** 2)))
                seeds.append(qs[near])
            seeds.append(reference)
            for q0 in seeds:
                try:
                    asm = inverse_kinematics(mech, p[task], data=self._data, q0=q0)  # type: ignore[attr-defined]
                except ClosedChainError:
                    continue
                qs[k], ok[k], residual[k] = asm.q, True, 0.0
                solved.append(k)
                break
            if not ok[k]:
                residual[k] = float(np.linalg.norm(
                    ee_position(mech, self._data, qs[k])[task] - p[task]))  # type: ignore[attr-defined]
        return IkResult(configurations=qs, success=ok, residual=residual, points=pts)
