"""The paper's serial arm: the 3R of Table 1 as a modified D-H table and its URDF."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

from ..errors import InvalidParameterError
from ..mechanisms.dh import DHRow, dh_urdf

__all__ = ["PAPER_3R_LIMITS_DEG", "PAPER_SERIAL_MODELS", "paper_3r_rows", "paper_3r_urdf"]

#: Joint limits of the paper's 3R arm (section 4.1), in degrees.
PAPER_3R_LIMITS_DEG: tuple[tuple[float, float], ...] = ((-100.0, 90.0), (-90.0, 45.0), (-90.0, 90.0))


def paper_3r_rows(
    a2: float = 0.15,
    d3: float = 0.01,
    d4: float = 0.10,
    limits_deg: Sequence[tuple[float, float]] = PAPER_3R_LIMITS_DEG,
) -> list[DHRow]:
    """Table 1 of the paper: the 3R arm, lengths in [m], limits in [deg]."""
    for key, value in (("a2", a2), ("d3", d3), ("d4", d4)):
        if not (math.isfinite(value) and value >= 0.0):
            raise InvalidParameterError(f"3R link length {key}={value!r} must be finite and >= 0 [m]")
    if len(limits_deg) != 3:
        raise InvalidParameterError(f"the 3R needs 3 joint limit pairs; got {len(limits_deg)}")
    lim = [(math.radians(lo), math.radians(hi)) for lo, hi in limits_deg]
    h = -math.pi / 2
    return [
        DHRow(0.0, 0.0, 0.0, joint="revolute", lower=lim[0][0], upper=lim[0][1], name="joint1"),
        DHRow(h, 0.0, 0.0, joint="revolute", lower=lim[1][0], upper=lim[1][1], name="joint2"),
        DHRow(0.0, a2, d3, joint="revolute", lower=lim[2][0], upper=lim[2][1], name="joint3"),
        DHRow(h, 0.0, d4, joint="fixed", name="ee_joint"),
    ]


def paper_3r_urdf(a2: float = 0.15, d3: float = 0.01, d4: float = 0.10) -> str:
    """URDF text of the paper's 3R arm (Table 1) with end-effector frame ``ee``."""
    return dh_urdf(paper_3r_rows(a2, d3, d4), name="paper_3r")


#: Generated serial models reachable by short name in :func:`pinclear.load_robot`.
PAPER_SERIAL_MODELS: dict[str, Callable[[], str]] = {"paper_3r": paper_3r_urdf}
