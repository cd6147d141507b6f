"""Pinocchio's own objects as users hand them over: ``(model, data)`` or a robot wrapper."""

from __future__ import annotations

import pinocchio as pin

from ..errors import BadConfigurationError, InvalidParameterError

__all__ = ["model_and_data"]


def model_and_data(model, data=None) -> tuple[pin.Model, pin.Data]:
    """``(pin.Model, pin.Data)`` from what a caller passed, checked against each other.

    ``model`` may be a ``pin.Model``, a ``pin.RobotWrapper`` or a pinclear
    :class:`~pinclear.mechanisms.robots.Robot` (their ``.data`` is used when ``data`` is
    None); ``data`` None with a bare model creates one.

    Raises:
        InvalidParameterError: ``model`` or ``data`` is not a Pinocchio object.
        BadConfigurationError: ``data`` was created from another model.
    """
    if not isinstance(model, pin.Model):
        inner = getattr(model, "model", None)
        if not isinstance(inner, pin.Model):
            raise InvalidParameterError(
                f"model must be a pin.Model, a pin.RobotWrapper or a pinclear Robot; got "
                f"{type(model).__name__}"
            )
        data = getattr(model, "data", None) if data is None else data
        model = inner
    if data is None:
        return model, model.createData()
    if not isinstance(data, pin.Data):
        raise InvalidParameterError(
            f"data must be the pin.Data of the model (model.createData()); got {type(data).__name__}"
        )
    if len(data.oMi) != model.njoints or len(data.oMf) != model.nframes:
        raise BadConfigurationError(
            f"data was created from another model: it has {len(data.oMi)} joints and "
            f"{len(data.oMf)} frames, model {model.name!r} has {model.njoints} and {model.nframes}; "
            "pass model.createData()"
        )
    return model, data
