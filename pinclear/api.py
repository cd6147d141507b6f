"""One-call entry points that take Pinocchio's own objects."""

from __future__ import annotations

import inspect
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from .clearance import ClearanceSpec
from .mechanisms.serial.mechanism import clearance_limit_state
from .reliability import ReliabilityResult, estimate, get_method

__all__ = ["failure_probability"]


def failure_probability(
    model: pin.Model,
    data: pin.Data,
    q: Sequence[float] | np.ndarray,
    frame: str | int,
    *,
    clearance: ClearanceSpec | None = None,
    e_max: float = 1e-3,
    component: str = "translation",
    method: str = "mc",
    **options,
) -> ReliabilityResult:
    """``p_f = P(e_T > e_max)`` of a serial arm at configuration ``q``.

    Args:
        model: Pinocchio model (the chain supporting ``frame`` is analysed).
        data: Its data (overwritten by forward kinematics).
        q: Configuration, ``model.nq`` entries (or one angle per DoF).
        frame: End-effector frame name or index.
        clearance: Clearance spec; default the paper's values (CONVENTIONS 4).
        e_max: Admissible error in [m] (translation) or [rad] (rotation).
        component: ``"translation"`` (``e_T = ||dp_t||``) or ``"rotation"``.
        method: ``"mc"``, ``"form"``, ``"sorm"``, ``"is"`` or ``"exact"``.
        **options: Passed to the method (e.g. ``n_samples``, ``target_cov``, ``seed``).

    Example:
        >>> import pinocchio as pin, pinclear
        >>> robot = pinclear.load_robot("paper_3r")
        >>> res = pinclear.failure_probability(robot.model, robot.data, [0.3, -1.0, -1.2],
        ...                                    "ee", n_samples=20_000, seed=1)
        >>> 0.0 < res.p_f < 1.0
        True
    """
    spec = clearance or ClearanceSpec()
    ls = clearance_limit_state(model, data, q, frame, spec, e_max=e_max, component=component)
    if "clearance" in inspect.signature(get_method(method)).parameters:
        options.setdefault("clearance", spec)
    return estimate(ls, method, **options)
