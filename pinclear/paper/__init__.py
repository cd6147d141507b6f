"""The paper's wing: its models, the 3R torus workspace and design family, its studies.

The 3R (Table 1), the 5R and CPM generators, the torus part of Eq. 18, the 3R family
of Eq. 19, and the studies that reproduce the paper's figures
(``pinclear paper 3r|5r|cpm``).

Nothing in the general tool imports from here; the generated models are reachable by
short name through :mod:`pinclear.mechanisms.robots`' registries.
"""

from __future__ import annotations

from .family import PAPER_3R_TOTAL, paper_3r_family, paper_3r_lengths
from .models import PAPER_3R_LIMITS_DEG, paper_3r_rows, paper_3r_urdf
from .torus import paper_3r_torus, paper_3r_torus_parameters

__all__ = [
    "PAPER_3R_LIMITS_DEG",
    "PAPER_3R_TOTAL",
    "paper_3r_family",
    "paper_3r_lengths",
    "paper_3r_rows",
    "paper_3r_torus",
    "paper_3r_torus_parameters",
    "paper_3r_urdf",
]
