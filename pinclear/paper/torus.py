"""The paper's 3R workspace: the torus part of Eq. 18 sized from the link lengths."""

from __future__ import annotations

import math
from collections.abc import Sequence

from ..errors import BadRegionError
from ..workspace.regions import TorusPart

__all__ = ["paper_3r_torus", "paper_3r_torus_parameters"]


def paper_3r_torus_parameters(a2: float, d4: float) -> tuple[float, float]:
    """Tube radius ``r_w`` and centre distance ``c_w`` of the 3R torus part (section 4.1).

    The paper's text says "if a2 <= d4 then r_w = d4/4, c_w = a2, and if a2 < d4 then
    r_w = a2/4, c_w = d4 + a2/2": both conditions read alike. We read the first as
    ``a2 >= d4``: it is the only reading under which the tube lies inside the
    reachable shell ``|a2 - d4| <= |p| <= a2 + d4`` for every design.

    Returns:
        ``(r_w, c_w)`` in [m].
    """
    for key, v in (("a2", a2), ("d4", d4)):
        if not (math.isfinite(v) and v > 0.0):
            raise BadRegionError(f"3R torus: {key}={v!r} must be a positive length [m]")
    if a2 >= d4:
        return d4 / 4.0, a2
    return a2 / 4.0, d4 + a2 / 2.0


def paper_3r_torus(
    a2: float,
    d4: float,
    *,
    theta_w: float = math.pi,
    phi_start: float = -math.pi / 2,
    n: int | Sequence[int] = (3, 8, 12),
) -> TorusPart:
    """The paper's torus-part workspace of the 3R (Eq. 18) for link lengths ``a2, d4``.

    Axis: base ``z`` (joint 1); tube centred in the plane ``z = 0`` (the plane of
    Fig. 4b), so its section is a disc in the arm plane around the horizontal reach
    ``c_w``. Default angle: the half torus ``phi in [-90, 90] deg`` in front of the
    arm, inside joint 1's range ``[-100, 90] deg`` with the margin the ``d3`` offset
    needs (the arm plane is ``d3`` to the side of the axis, which turns a point's
    azimuth by up to ``atan(d3 / reach)``).
    """
    r_w, c_w = paper_3r_torus_parameters(a2, d4)
    return TorusPart(c_w=c_w, r_w=r_w, theta_w=theta_w, phi_start=phi_start, n=n)
