"""The exact conditional method (``method="exact"``); see :mod:`.estimator`."""

from .estimator import conditional_exact, conditional_log_pf, conditional_log_pf_spa

__all__ = ["conditional_exact", "conditional_log_pf", "conditional_log_pf_spa"]
