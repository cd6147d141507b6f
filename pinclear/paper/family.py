"""The paper's 3R design family (Eq. 19, Fig. 8): ``t -> (a2, d4)`` with ``a2 + d4`` fixed."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import pinocchio as pin

from ..errors import InvalidParameterError

__all__ = ["PAPER_3R_TOTAL", "paper_3r_family", "paper_3r_lengths"]

#: The paper's constraint ``a2 + d4 = 0.25 m`` (Eq. 19).
PAPER_3R_TOTAL = 0.25


def paper_3r_lengths(t: float, total: float = PAPER_3R_TOTAL) -> tuple[float, float]:
    """``(a2, d4)`` of the 3R design at auxiliary coordinate ``t`` (section 4.1).

    ``t = 2 / sqrt(2) a2 = sqrt(2) a2`` and ``a2 + d4 = total`` (Eq. 19).

    Raises:
        InvalidParameterError: ``t`` outside ``(0, sqrt(2) total)`` (a link would have
            zero or negative length).
    """
    t_max = math.sqrt(2.0) * total
    if not (math.isfinite(t) and 0.0 < t < t_max):
        raise InvalidParameterError(
            f"t={t!r} gives a2 = t/sqrt(2) = {t / math.sqrt(2.0) if math.isfinite(t) else t!r} and "
            f"d4 = {total} - a2; both lengths must be positive, so t must be in (0, {t_max:.6g}) [m]"
        )
    a2 = t / math.sqrt(2.0)
    return a2, total - a2


def paper_3r_family(
    *,
    d3: float = 0.01,
    total: float = PAPER_3R_TOTAL,
    region_n: Sequence[int] = (3, 8, 12),
    clearance=None,
    e_max: float = 1e-3,
    component: str = "translation",
) -> Callable[[float], tuple[object, object, dict]]:
    """The family of Fig. 8: ``t -> (3R mechanism, torus part of Eq. 18, lengths)``."""
    from ..mechanisms.serial import SerialMechanism
    from .models import paper_3r_urdf
    from .torus import paper_3r_torus

    def build(t: float):
        a2, d4 = paper_3r_lengths(t, total)
        model = pin.buildModelFromXML(paper_3r_urdf(a2, d3, d4))
        mech = SerialMechanism(
            model,
            "ee",
            clearance=clearance,
            e_max=e_max,
            component=component,
            name=f"paper_3r(a2={a2:.4g}, d4={d4:.4g})",
        )
        return mech, paper_3r_torus(a2, d4, n=region_n), {"a2": a2, "d4": d4}

    return build
