"""Closed chains as mechanisms: :class:`ClosedChainMechanism` (the Mechanism protocol).

The workspace, index and CLI layers need of a mechanism: the limit state at a
configuration, the positioning Jacobian (for the dexterity and GCI), the end-effector
position, configurations for task-space points, and a pose resolved from what a user
typed. :class:`ClosedChainMechanism` provides them for any :class:`ClosedChain`, with
loop closure (assembly by Newton on all joints) as the inverse kinematics.

``pose(values)`` takes the **active joint values** in actuator order (``mech.active``),
[rad] for revolute and [m] for prismatic actuators: the passive joints are found by
closing the loops from the sidecar's reference configuration (which fixes the working
and assembly mode). A full configuration with ``model.nq`` entries is accepted too and
used as the initial guess of the closure, and ``{"point": [x, y(, z)]}`` solves the
inverse kinematics of an end-effector task point [m].

Planar mechanisms (a 2-D task such as the 5R's ``(x, y)``) average over the region's
projection on the task plane: region points must then share one value of the
non-task coordinates (e.g. a box with a single layer in ``z``), otherwise a
volume-weighted average would weight the plane unevenly; anything else is refused.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import pinocchio as pin

from ..._validate import configuration, joint_limits_violation
from ...clearance import ClearanceSpec
from ...errors import (
    BadConfigurationError,
    BadRegionError,
    ClosedChainError,
    InvalidParameterError,
    UnknownFrameError,
)
from ...limit_state import (
    ClearanceLimitState,
    NonlinearLimitState,
    check_component,
    check_e_max,
    check_error_model,
)
from ...limit_state.linear import Component
from ..protocol import IkResult, Pose, check_random_contact
from .assembly import assemble, closed_positioning_jacobian, ee_position, inverse_kinematics
from .chain import ClosedChain
from .propagation import PROPAGATION_RULES, PropagationRule, closed_limit_state
from .singularity import DEFAULT_SINGULAR_TOL, singularity_info

__all__ = ["ClosedChainMechanism"]


@dataclass(frozen=True)
class ClosedChainMechanism:
    """A closed-chain mechanism seen by the workspace, index and CLI layers.

    Attributes:
        mechanism: The closed chain (:func:`pinclear.mechanisms.closed.load_closed_chain`).
        clearance: Clearance spec (default: the paper's values; passive joints get no
            axial clearance).
        e_max: Admissible error in [m] (or [rad]).
        component: ``"translation"`` or ``"rotation"``.
        rule: Propagation rule, ``"closure"`` (default) or ``"paper"``.
        name: Name for reports (default: the mechanism's).
        singular_tol: Singular-value ratio below which a pose is near a singularity.
        data: The mechanism's own ``pin.Data`` (overwritten by every call).
    """

    mechanism: ClosedChain = field(repr=False)
    clearance: ClearanceSpec | None = None
    e_max: float = 1e-3
    component: Component = "translation"
    rule: PropagationRule = "closure"
    name: str = ""
    singular_tol: float = DEFAULT_SINGULAR_TOL
    data: pin.Data = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "e_max", check_e_max(self.e_max))
        check_component(self.component)
        if self.rule not in PROPAGATION_RULES:
            raise InvalidParameterError(
                f'rule="{self.rule}" is not a propagation rule; valid: {list(PROPAGATION_RULES)}'
            )
        if not self.name:
            object.__setattr__(self, "name", self.mechanism.name)
        object.__setattr__(self, "data", self.mechanism.data())

    def with_frame(self, frame: str | None) -> ClosedChainMechanism:
        """The same mechanism with end-effector ``frame`` (None: unchanged).

        Raises:
            UnknownFrameError: ``frame`` is not a frame of the model.
        """
        mech = self.mechanism
        if frame is None or frame == mech.ee_frame:
            return self
        if not mech.model.existFrame(frame):
            raise UnknownFrameError(frame, [f.name for f in mech.model.frames])
        return replace(self, mechanism=replace(mech, ee_frame=frame))

    def _assemble(self, values):
        mech = self.mechanism
        if values is None:
            return assemble(mech, mech.q_reference[mech.active_q], data=self.data)
        if isinstance(values, Mapping):
            if "point" not in values:
                raise BadConfigurationError(f'pose mapping {dict(values)!r} needs a "point" key')
            return inverse_kinematics(mech, values["point"], data=self.data)
        vals = configuration("q", values)
        if vals.size == len(mech.active):
            return assemble(mech, vals, data=self.data)
        if vals.size == mech.model.nq:
            return assemble(mech, vals[mech.active_q], data=self.data, q0=vals)
        raise BadConfigurationError(
            f'q for closed chain "{mech.name}" takes the {len(mech.active)} active joint '
            f"values {list(mech.active)} [rad or m] (or a full configuration of "
            f"{mech.model.nq}); got {vals.size} values"
        )

    def _check_limits(self, vals: np.ndarray) -> None:
        """Refuse active joint values outside their limits (``vals``: active or full ``q``)."""
        mech = self.mechanism
        active = np.atleast_1d(mech.active_q)
        full = np.array(mech.q_reference, dtype=float)
        if vals.size == active.size:
            full[active] = vals
        elif vals.size == full.size:
            full = vals
        else:
            return  # the wrong length is refused by the assembly, naming what is valid
        problem = joint_limits_violation(mech.model, full, coordinates=active)
        if problem:
            raise BadConfigurationError(problem)

    def pose(
        self, values: Sequence[float] | Mapping | None = None, *, allow_outside_limits: bool = False
    ) -> Pose:
        """Assemble the loops at ``values`` (see the module docstring).

        ``info`` has ``mechanism``, ``rule``, ``active_joints``, ``q_active``, ``q``,
        ``ee_frame``, ``ee_position``, ``near_singular``, ``singularity`` and ``warnings``.

        Raises:
            ClosedChainError: the configuration cannot be assembled / point out of reach.
            BadConfigurationError: wrong number of values.
        """
        mech = self.mechanism
        if values is not None and not isinstance(values, Mapping) and not allow_outside_limits:
            self._check_limits(configuration("q", values))
        asm = self._assemble(values)
        sing = singularity_info(mech, self.data, asm.q, tol=self.singular_tol)
        warn = []
        if sing.near_type2:
            warn.append(
                f"near a type II singularity (sigma ratio {sing.type2:.2e} < {self.singular_tol:g}): "
                "errors are amplified without bound, p_f approaches 1"
            )
        if sing.near_type1:
            warn.append(f"near a type I singularity (sigma ratio {sing.type1:.2e}): workspace boundary")
        if self.rule == "paper":
            warn.append('rule "paper" is the coordinate-wise minimum of Eq. 13: only method "mc" applies')
        info = {
            "mechanism": mech.name,
            "rule": self.rule,
            "active_joints": list(mech.active),
            "q_active": asm.q_active.tolist(),
            "q": asm.q.tolist(),
            "ee_frame": mech.ee_frame,
            "ee_position": ee_position(mech, self.data, asm.q).tolist(),
            "near_singular": bool(sing.near_type2),
            "singularity": sing.to_dict(),
            "warnings": warn,
        }
        return Pose(q=asm.q, info=info)

    def near_singular(self, q) -> bool:
        """Whether ``q`` is near a type II singularity (errors amplified without bound)."""
        return bool(
            singularity_info(
                self.mechanism, self.data, np.asarray(q, float), tol=self.singular_tol
            ).near_type2
        )

    @property
    def frame(self) -> str:
        """The end-effector frame name."""
        return self.mechanism.ee_frame

    @property
    def frame_name(self) -> str:
        """The end-effector frame name (as :attr:`frame`)."""
        return self.mechanism.ee_frame

    @property
    def chain(self) -> ClosedChain:
        """The closed chain (the :attr:`mechanism` field)."""
        return self.mechanism

    def limit_state_at(self, q, model: str = "linear") -> ClearanceLimitState | NonlinearLimitState:
        """Limit state at an assembled configuration ``q`` (see :meth:`near_singular`);
        ``model="nonlinear"``: the loop re-closed per sample (:meth:`exact_limit_state`)."""
        if check_error_model(model) == "nonlinear":
            return self.exact_limit_state(q)
        return self.linear_limit_state(q)

    def exact_limit_state(self, q) -> NonlinearLimitState:
        """The exact-kinematics limit state at ``q``: the loop re-closed per sample
        (:func:`pinclear.mechanisms.closed.exact.closed_nonlinear_limit_state`; rule
        ``"closure"`` only)."""
        from .exact import closed_nonlinear_limit_state

        return closed_nonlinear_limit_state(self, q)

    def limit_states(self, qs: Sequence) -> list[ClearanceLimitState]:
        """Linear limit states at each configuration of ``qs``."""
        return [self.linear_limit_state(q) for q in qs]

    def linear_limit_state(self, q) -> ClearanceLimitState:
        """The first-order limit state at ``q`` (under the mechanism's rule; random contact,
        see :func:`~pinclear.mechanisms.protocol.check_random_contact`)."""
        check_random_contact(self.clearance, self.name)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            return closed_limit_state(
                self.mechanism,
                self.data,
                np.asarray(q, float),
                self.clearance,
                e_max=self.e_max,
                component=self.component,
                rule=self.rule,
                singular_tol=self.singular_tol,
            )

    def positioning_jacobian(self, q) -> np.ndarray:
        """``(n_task, n_active)`` closed-chain positioning Jacobian at ``q``."""
        jac, _ = closed_positioning_jacobian(self.mechanism, self.data, np.asarray(q, float))
        return jac

    def position(self, q) -> np.ndarray:
        """End-effector position at ``q`` in [m]."""
        return ee_position(self.mechanism, self.data, np.asarray(q, float))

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
                f"value (e.g. a box with a single {names} layer: n=(kx, ky, 1)), got a spread of "
                f"{np.ptp(pts[:, other], axis=0).max():.3g} m"
            )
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
                    asm = inverse_kinematics(mech, p[task], data=self.data, q0=q0)
                except ClosedChainError:
                    continue
                qs[k], ok[k], residual[k] = asm.q, True, 0.0
                solved.append(k)
                break
            if not ok[k]:
                residual[k] = float(np.linalg.norm(ee_position(mech, self.data, qs[k])[task] - p[task]))
        return IkResult(configurations=qs, success=ok, residual=residual, points=pts)
