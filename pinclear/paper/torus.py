"""The paper's 3R workspace: the torus part of Eq. 18 sized from the link lengths.

Two things in the text are readings (:mod:`pinclear.paper.readings`):

* the branch of Eq. 18 (``reading``): the text's two conditions, "if a2 <= d4" and
  "if a2 < d4", read alike, so one of them is a typo;
* where the tube sits (``placement``): the text says only that the torus part is
  "inscribed within the usable workspace" (Fig. 7a is not in the text).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from ..errors import BadRegionError
from ..workspace.regions import TorusPart

__all__ = ["TORUS_BRANCHES", "paper_3r_torus", "paper_3r_torus_parameters"]

#: Readings of Eq. 18's branch, named by the condition under which ``r_w = d4/4`` and
#: ``c_w = a2`` (otherwise ``r_w = a2/4``, ``c_w = d4 + a2/2``).
TORUS_BRANCHES = ("a2>=d4", "a2<=d4")


def paper_3r_torus_parameters(a2: float, d4: float, *, reading: str = "a2>=d4") -> tuple[float, float]:
    """Tube radius ``r_w`` and centre distance ``c_w`` of the 3R torus part (section 4.1).

    The paper's text says "if a2 <= d4 then r_w = d4/4, c_w = a2, and if a2 < d4 then
    r_w = a2/4, c_w = d4 + a2/2": both conditions read alike. ``reading="a2>=d4"``
    (default) reads the first as ``a2 >= d4``: the only reading under which the tube
    lies inside the reachable shell ``|a2 - d4| <= |p| <= a2 + d4`` for every design.
    ``reading="a2<=d4"`` keeps the first condition as printed (so the second is
    ``a2 > d4``); its tube leaves the shell for ``a2 < 0.625 d4``.

    Returns:
        ``(r_w, c_w)`` in [m].

    Raises:
        BadRegionError: a length is not positive, or ``reading`` is not one of
            :data:`TORUS_BRANCHES`.
    """
    for key, v in (("a2", a2), ("d4", d4)):
        if not (math.isfinite(v) and v > 0.0):
            raise BadRegionError(f"3R torus: {key}={v!r} must be a positive length [m]")
    if reading not in TORUS_BRANCHES:
        raise BadRegionError(
            f"3R torus: reading={reading!r} is not an Eq. 18 branch; valid: {list(TORUS_BRANCHES)}"
        )
    first = a2 >= d4 if reading == "a2>=d4" else a2 <= d4
    if first:
        return d4 / 4.0, a2
    return a2 / 4.0, d4 + a2 / 2.0


def paper_3r_torus(
    a2: float,
    d4: float,
    *,
    theta_w: float = math.pi,
    phi_start: float = -math.pi / 2,
    n: int | Sequence[int] = (3, 8, 12),
    reading: str = "a2>=d4",
    z_w: float = 0.0,
) -> TorusPart:
    """The paper's torus-part workspace of the 3R (Eq. 18) for link lengths ``a2, d4``.

    Axis: base ``z`` (joint 1); tube centred in the plane ``z = z_w`` (default 0, the
    plane of Fig. 4b), so its section is a disc in the arm plane around the horizontal
    reach ``c_w``. Default angle: the half torus ``phi in [-90, 90] deg`` in front of
    the arm, inside joint 1's range ``[-100, 90] deg`` with the margin the ``d3`` offset
    needs (the arm plane is ``d3`` to the side of the axis, which turns a point's
    azimuth by up to ``atan(d3 / reach)``). ``reading``: the branch of Eq. 18
    (:func:`paper_3r_torus_parameters`).
    """
    r_w, c_w = paper_3r_torus_parameters(a2, d4, reading=reading)
    if not math.isfinite(z_w):
        raise BadRegionError(f"3R torus: z_w={z_w!r} must be a finite height [m]")
    return TorusPart(c_w=c_w, r_w=r_w, theta_w=theta_w, phi_start=phi_start, n=n, center=(0.0, 0.0, z_w))
