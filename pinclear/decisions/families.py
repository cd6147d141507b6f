"""The paper's design families for ``pinclear optimize``: 3R ``t``, 5R ``L1, L2, L3``, CPM ``l1, l2``.

Each family maps its design variables to ``(mechanism, region)``:

- ``paper_3r``: ``t`` with ``a2 + d4 = total`` (:mod:`pinclear.paper.family`); region:
  the design's own torus part (Eq. 18) unless ``[region]`` fixes one;
- ``paper_5r``: ``L1, L2, L3`` (:func:`pinclear.paper.mechanisms.paper_5r`); the simplex
  ``L1 + L2 + L3 = total`` is a ``[[design.equality]]`` of the study; region: a fixed
  ``[region]`` (a box at ``z = 0``) or ``[design] region = "miw"``, the grid nodes inside
  the design's maximal inscribed circle
  (:func:`pinclear.mechanisms.closed.grids.max_inscribed_circle`, centre on the symmetry
  axis, as in the paper's study);
- ``paper_cpm``: ``l1, l2`` (:func:`pinclear.paper.mechanisms.paper_cpm`), with
  ``l1 + l2`` fixed by an equality; region: a fixed ``[region]``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from ..errors import BadRegionError, InvalidParameterError

__all__ = ["FAMILIES", "family_builder", "miw_region"]

#: Family name -> its design variables (every one must be named in ``[design.variables]``).
FAMILIES: dict[str, tuple[str, ...]] = {
    "paper_3r": ("t",),
    "paper_5r": ("L1", "L2", "L3"),
    "paper_cpm": ("l1", "l2"),
}


def miw_region(chain, n: int = 21):
    """The grid nodes of the 5R design ``chain`` inside its maximal inscribed circle.

    The grid is the paper study's (``n`` columns over ``|x| <= L1 + L2 - |O A_i|``,
    ``0 <= y <= L1 + L2``); the circle is centred on ``x = 0``.

    Raises:
        BadRegionError: the design has no usable workspace on that grid.
    """
    from ..mechanisms.closed.grids import max_inscribed_circle, solve_task_grid
    from ..workspace import PointSet

    p = chain.parameters
    reach = p["L1"] + p["L2"]
    half = max(reach - p.get("OA", p["L3"]), 1e-3)
    xs = np.linspace(-half, half, n)
    ys = np.linspace(0.0, reach, int(round(n * reach / (2 * half))) + 1)
    g = solve_task_grid(chain, [xs, ys])
    cx, cy, r = max_inscribed_circle(g.usable, xs, ys, centre_x=0.0)
    inside = g.usable & ((g.points[..., 0] - cx) ** 2 + (g.points[..., 1] - cy) ** 2 <= r * r)
    if not inside.any():
        raise BadRegionError(f"5R design {dict(p)} has no usable workspace on a {n}-column grid")
    pts = g.points[inside]
    return PointSet(np.column_stack([pts[:, 0], pts[:, 1], np.zeros(len(pts))]))


def _check_names(family: str, variables: Sequence) -> None:
    names = sorted(v.name for v in variables)
    if names != sorted(FAMILIES[family]):
        raise InvalidParameterError(
            f"family {family!r} has the design variables {list(FAMILIES[family])}; got {names}"
        )


def family_builder(design: Mapping, variables: Sequence, region, e_max: float):
    """``values -> (mechanism, region)`` for the family ``design["family"]``.

    Args:
        design: The study's ``[design]`` table.
        variables: The :class:`~pinclear.decisions.optimize.DesignVariable` list, in the
            order of ``values``.
        region: The fixed region, or None (the family's own rule).
        e_max: Admissible error in [m].

    Raises:
        InvalidParameterError: an unknown family or wrong variable names.
        BadRegionError: a family without its own region rule and no ``[region]``.
    """
    family = design.get("family")
    if family not in FAMILIES:
        raise InvalidParameterError(
            f"design family={family!r} is not valid; valid: {list(FAMILIES)} or none (a URDF)"
        )
    _check_names(family, variables)
    names = [v.name for v in variables]
    if family == "paper_3r":
        from ..paper.family import paper_3r_family

        fam = paper_3r_family(
            total=design.get("total", 0.25), e_max=e_max, region_n=design.get("region_n", (3, 8, 12))
        )
        return _ThreeR(fam, region)
    rule = design.get("region")
    if family == "paper_cpm" and rule is not None:
        raise InvalidParameterError(f"family 'paper_cpm' takes a fixed [region]; got region={rule!r}")
    if rule not in (None, "miw"):
        raise InvalidParameterError(
            f"[design] region={rule!r} is not valid; valid: 'miw' or a [region] table"
        )
    if region is None and rule is None:
        raise BadRegionError(f'family {family!r} needs a fixed [region] (or [design] region = "miw", 5R)')
    return _Closed(family, tuple(names), region, e_max, int(design.get("grid_n", 21)))


class _ThreeR:
    """The 3R family's builder (a picklable callable)."""

    def __init__(self, fam, region):
        self.fam, self.region = fam, region

    def __call__(self, values):
        mech, torus, _ = self.fam(float(values[0]))
        return mech, torus if self.region is None else self.region


class _Closed:
    """The 5R / CPM family's builder (a picklable callable)."""

    def __init__(self, family: str, names: tuple[str, ...], region, e_max: float, grid_n: int):
        self.family, self.names, self.region, self.e_max, self.grid_n = family, names, region, e_max, grid_n

    def __call__(self, values):
        from ..mechanisms import load_mechanism
        from ..paper.mechanisms import paper_5r, paper_cpm

        lengths = {n: float(x) for n, x in zip(self.names, values, strict=True)}
        chain = (paper_5r if self.family == "paper_5r" else paper_cpm)(**lengths)
        mech = load_mechanism(chain, e_max=self.e_max)
        return mech, self.region if self.region is not None else miw_region(chain, self.grid_n)
