"""Limit states ``g(u) = e_max - e_T(u)`` at one pose: linear, nonlinear and second order.

- :mod:`.linear`: :class:`ClearanceLimitState` on a :class:`LinearErrorModel`
  (CONVENTIONS 5-6).
- :mod:`.nonlinear`: :class:`NonlinearLimitState`, the exact error of the same ``u``
  paired with the linear one.
- :mod:`.quadratic`: :class:`QuadraticErrorModel` and
  :class:`ConditionalQuadraticLimitState`, the control of the nonlinear estimator.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import lazy_getattr
from .linear import (
    COMPONENTS,
    ClearanceLimitState,
    Component,
    LinearErrorModel,
    NoConditionalStructureError,
    check_component,
    check_e_max,
    squared_threshold,
)
from .nonlinear import ERROR_MODELS, ErrorModel, NonlinearLimitState, check_error_model, screw_vector

if TYPE_CHECKING:
    from .quadratic import DIFFERENCES, ConditionalQuadraticLimitState, QuadraticErrorModel, quadratic_model

#: The second-order names, imported on first use (the linear path never needs them).
__getattr__ = lazy_getattr(
    __name__,
    {
        name: ".quadratic"
        for name in (
            "DIFFERENCES",
            "ConditionalQuadraticLimitState",
            "QuadraticErrorModel",
            "quadratic_model",
        )
    },
)

__all__ = [
    "COMPONENTS",
    "DIFFERENCES",
    "ERROR_MODELS",
    "LIMIT_STATE_TYPES",
    "ClearanceLimitState",
    "Component",
    "ConditionalQuadraticLimitState",
    "ErrorModel",
    "LinearErrorModel",
    "NoConditionalStructureError",
    "NonlinearLimitState",
    "QuadraticErrorModel",
    "check_component",
    "check_e_max",
    "squared_threshold",
    "check_error_model",
    "quadratic_model",
    "screw_vector",
]

#: Error model -> the class of the limit states it builds (what the reliability
#: registry reads to say which methods apply, before any limit state exists).
LIMIT_STATE_TYPES: dict[str, type] = {"linear": ClearanceLimitState, "nonlinear": NonlinearLimitState}
