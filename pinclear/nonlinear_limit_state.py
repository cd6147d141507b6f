"""The nonlinear (exact-kinematics) limit state, ``g(u) = e_max - e_T(u)`` with ``e_T`` exact.

:class:`NonlinearLimitState` pairs the linear limit state at a pose
(:class:`pinclear.limit_state.ClearanceLimitState`, the first-order model of
CONVENTIONS 5-6) with a *backend* that computes the exact end-effector error of the
same standard normals ``u``: for serial arms the composition of the clearance
displacements ``exp(de_j)`` (:func:`pinclear.mechanisms.serial.propagation.exact_errors`),
for closed chains the loop re-closed for every sample
(:mod:`pinclear.mechanisms.nonlinear`). Both share ``u``, ``dim`` and the clearance
model, so the linear model serves as a control variate on common samples
(:mod:`pinclear.reliability.control_variate`).

It follows :class:`~pinclear.reliability.protocols.ErrorLimitState` only: it has no
exact gradient, Hessian or conditional Gaussian structure, so ``form``, ``sorm``,
``is`` and ``exact`` refuse it; ``mc`` and the control-variate estimator apply.
This module does not import Pinocchio (the backend is any callable).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .errors import InvalidParameterError, ReliabilityError
from .limit_state import COMPONENTS, ClearanceLimitState

__all__ = [
    "ERROR_MODELS",
    "NONLINEAR_METHODS",
    "NonlinearLimitState",
    "check_error_model",
    "refuse_method",
]

#: Error models every mechanism offers (``--model``).
ERROR_MODELS = ("linear", "nonlinear")
#: Estimators that apply to a nonlinear limit state: plain Monte Carlo on it, and the
#: control variate ``p_nl = p_lin + E[1_nl - 1_lin]``.
NONLINEAR_METHODS = ("mc", "mc-cv")


def check_error_model(model: str) -> str:
    """Validate an error-model name (``"linear"`` or ``"nonlinear"``)."""
    if model not in ERROR_MODELS:
        raise InvalidParameterError(f"error model {model!r} is not valid; valid: {list(ERROR_MODELS)}")
    return model


def refuse_method(method: str) -> None:
    """Raise unless ``method`` applies to a nonlinear limit state (message names what does)."""
    if method not in NONLINEAR_METHODS:
        raise ReliabilityError(
            f"method {method!r} needs the linear error model (exact gradients, Hessians or the "
            "conditional Gaussian structure); with model 'nonlinear' use method 'mc' (plain Monte "
            "Carlo on the exact kinematics) or 'mc-cv' (the linear model as a control variate on "
            "common samples), or model 'linear'"
        )


@dataclass(frozen=True)
class NonlinearLimitState:
    """``g(u) = e_max - ||dp_exact(u)||`` at one pose.

    Attributes:
        linear: The first-order limit state at the same pose (same ``u``, clearances,
            ``e_max`` and component).
        backend: ``backend(u) -> (N, 6)`` exact errors ``[dp_r; dp_t]`` (paper order)
            for standard normals ``u`` ``(N, dim)``; rows that cannot be computed (a
            loop that does not close) are ``inf``.
        note: How the exact error is computed (for reports).
        near_singular: The pose is near a type II singularity.
        chunk_size: Samples per backend call (memory bound; does not change values).
    """

    linear: ClearanceLimitState
    backend: Callable[[np.ndarray], np.ndarray] = field(repr=False)
    note: str = ""
    near_singular: bool = False
    chunk_size: int = 4096

    model = "nonlinear"

    @property
    def dim(self) -> int:
        """Dimension of ``u`` (the linear model's)."""
        return self.linear.dim

    @property
    def e_max(self) -> float:
        """Admissible error [m or rad]."""
        return self.linear.e_max

    @property
    def component(self) -> str:
        """``"translation"`` or ``"rotation"``."""
        return self.linear.component

    @property
    def clearance(self):
        """The clearance spec behind the limit state (recorded in every result)."""
        return self.linear.clearance

    @property
    def clearances(self):
        """The resolved clearance model."""
        return self.linear.clearances

    def full_errors(self, u: np.ndarray) -> np.ndarray:
        """Exact errors ``(N, 6)`` ``[dp_r; dp_t]``, evaluated in chunks."""
        u = np.atleast_2d(np.asarray(u, dtype=float))
        if u.shape[1] != self.dim:
            raise InvalidParameterError(f"u has {u.shape[1]} columns; the limit state has dim {self.dim}")
        out = np.empty((u.shape[0], 6))
        for start in range(0, u.shape[0], self.chunk_size):
            stop = min(start + self.chunk_size, u.shape[0])
            out[start:stop] = self.backend(u[start:stop])
        return out

    def errors(self, u: np.ndarray) -> np.ndarray:
        """The measured exact error vector ``(N, 3)``."""
        return self.full_errors(u)[:, COMPONENTS[self.component]]

    def e_t(self, u: np.ndarray) -> np.ndarray:
        """Exact performance ``e_T(u)`` ``(N,)`` (``inf`` where a loop cannot close)."""
        err = self.errors(u)
        out = np.linalg.norm(np.where(np.isfinite(err), err, 0.0), axis=1)
        out[~np.all(np.isfinite(err), axis=1)] = np.inf
        return out

    def value(self, u: np.ndarray) -> np.ndarray:
        """``g(u) = e_max - e_T(u)``; failure where ``g < 0``."""
        return self.e_max - self.e_t(u)
