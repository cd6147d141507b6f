"""Everything that turns a pose into a linear error model: serial arms and closed chains.

:func:`load_mechanism` gives a :class:`Mechanism` from a name, a URDF path or Pinocchio's
own objects; :mod:`.serial` and :mod:`.closed` hold the two kinds side by side, and
:mod:`.robots` the named robots (example-robot-data, generated models).
"""

from __future__ import annotations

from .load import is_closed_chain, load_mechanism
from .protocol import IkResult, Mechanism, Pose
from .robots import Robot, load_robot

__all__ = ["IkResult", "Mechanism", "Pose", "Robot", "is_closed_chain", "load_mechanism", "load_robot"]
