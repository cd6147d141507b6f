"""First-order reliability (FORM, paper Appendix A.2) with every design point it finds.

The package holds three parts and the method that joins them:

- :mod:`.search`: the multi-start iHLRF design-point search (:func:`find_design_points`,
  its starts, the symmetry/mirror starts) and the paper's single search from the origin;
- :mod:`.series`: the series system, the union of the tangent half-spaces at the points;
- :mod:`.trust`: the trust checks and warnings that decide ``diagnostics.trusted``,
  including the comparison with the independent subset-simulation probe;
- :mod:`.method`: :func:`form` itself.

SORM and importance sampling reuse the search, the series system and the trust checks
through the public names exported here.
"""

from __future__ import annotations

from .method import VARIANTS, form
from .search import (
    PROBE_STARTS,
    SYMMETRY_BETA_MARGIN,
    find_design_points,
    ihlrf,
    origin_point,
    principal_curvatures,
    search_with_probe,
)
from .series import MAX_EXACT_UNION, NEGLIGIBLE_TERM, alphas, series_system, union_of_points
from .trust import (
    DEFAULT_CHECK,
    PROBE_SIGMAS,
    TRUST_RATIO,
    curvature_factors,
    form_diagnostics,
    probe_check,
    ratio_off,
    run_probe,
)

__all__ = [
    "DEFAULT_CHECK",
    "MAX_EXACT_UNION",
    "NEGLIGIBLE_TERM",
    "PROBE_SIGMAS",
    "PROBE_STARTS",
    "SYMMETRY_BETA_MARGIN",
    "TRUST_RATIO",
    "VARIANTS",
    "alphas",
    "curvature_factors",
    "find_design_points",
    "form",
    "form_diagnostics",
    "ihlrf",
    "origin_point",
    "principal_curvatures",
    "probe_check",
    "ratio_off",
    "run_probe",
    "search_with_probe",
    "series_system",
    "union_of_points",
]
