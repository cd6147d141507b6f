"""What both sensitivity estimators share.

The parameter order, the result type, the score of a clearance mean and the unpacking of
the stacked sums into :class:`SensitivityEstimate` (derivation: docs/methods.md,
"Sensitivities of p_f").
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

__all__ = ["MAGNITUDES", "PARAMETERS", "SensitivityEstimate", "perturbed"]

#: The five clearance parameters of a joint, in standard-normal order (CONVENTIONS 3).
PARAMETERS = ("beta_z", "beta_xy", "gamma", "b_xy", "b_z")
#: Columns of the magnitudes (``e_T`` is homogeneous of degree one in them).
MAGNITUDES = (0, 1, 3, 4)
DEFAULT_MC_SAMPLES = 100_000
DEFAULT_EXACT_SAMPLES = 4096
#: Step of the exact tails' central differences along a random direction, in units of
#: the conditional standard deviations (eigen-directions of ``S``; the smallest floored
#: at ``sqrt(STEP_FLOOR)`` of the largest).
STEP = 0.03
STEP_FLOOR = 1e-6
#: Relative accuracy of the exact tails of the correction term (their error enters the
#: second differences divided by ``STEP**2``: about 1e-4 of the curvature).
EXACT_RTOL = 1e-7
#: Share of the angle samples that also get the exact tails, at least one per replicate
#: (the control variate's correction term: at 32 rows out of 4096, on the RQMC points,
#: its share of the p_f variance is 1e-8 to 5e-4 on the 3R and UR5, p_f from 0.15 to
#: 1e-14; ``details["correction_variance_share"]``).
EXACT_FRACTION = 1.0 / 256.0
#: Cost of an exact correction row (three exact tails and a saddle-point one with
#: derivatives) in saddle-point rows with derivatives, for the growth with ``target_cov``.
EXACT_ROW_COST = 8.0
_CHUNK = 8192


@dataclass(frozen=True)
class SensitivityEstimate:
    """``p_f`` and its derivatives from one set of samples.

    Attributes:
        method: ``"mc"`` or ``"exact"``.
        p_f, std_error: The failure probability and its standard error.
        dmean, dmean_se: ``(n, 5)`` ``dp_f / dm`` per joint and parameter (order
            :data:`PARAMETERS`) and standard errors; NaN where the score is undefined
            (a zero mean or a zero cov under Monte Carlo).
        dscale, dscale_se: ``(n,)`` ``dp_f / ds_j`` at ``s = 1`` for a factor ``s_j``
            scaling joint ``j``'s four magnitudes (``Bz, Bxy, bxy, bz``; the angle
            untouched): ``sum_k m_k dp_f / dm_k``.
        dcov, dcov_se: ``dp_f / dc`` for one common shift of every joint's cov.
        demax, demax_se: ``dp_f / de_max``.
        n_samples: Samples (MC) or angle samples (exact).
        seed: Seed used.
        seconds: Wall time.
        details: Method-specific numbers (proposal, tail count).
    """

    method: str
    p_f: float
    std_error: float
    dmean: np.ndarray = field(repr=False)
    dmean_se: np.ndarray = field(repr=False)
    dscale: np.ndarray = field(repr=False)
    dscale_se: np.ndarray = field(repr=False)
    dcov: float
    dcov_se: float
    demax: float
    demax_se: float
    n_samples: int
    seed: int | None
    seconds: float
    details: dict = field(default_factory=dict, repr=False)


def _mean_score(xi: np.ndarray, means: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """``d log f / dm`` at fixed cov, ``(k, n, 5)``; NaN where ``m = 0`` or ``c = 0``."""
    c = cov[None, :, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (xi * xi + xi / c - 1.0) / means[None]
    bad = (means == 0.0) | (cov[:, None] == 0.0)
    s[:, bad] = np.nan
    return s


def _moments(acc: np.ndarray, acc2: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    mean = acc / n
    var = np.maximum(acc2 / n - mean * mean, 0.0)
    return mean, np.sqrt(var / max(n - 1, 1))


def _independent_normals(limit_state, what: str) -> None:
    """The score-function weights assume five independent normals per joint (Eq. 3 read
    as independent); a shared ``xi`` is refused with a message saying so."""
    from ..errors import ReliabilityError

    states = limit_state if isinstance(limit_state, (list, tuple)) else [limit_state]
    for ls in states:
        if any(ls.clearances.shared):
            raise ReliabilityError(
                f"{what} needs five independent normals per joint; this clearance spec reads Eq. 3 "
                'with xi = "per_joint" (one normal per joint): use xi = "independent", or finite '
                "differences of p_f"
            )


def _random_contact(limit_state, what: str) -> None:
    """The sensitivities ``what`` take the random contact model's layout (one angle per
    joint); a limit state under loaded contact is refused, pointing to ``dpf_dmass``."""
    from ..errors import ReliabilityError

    if getattr(getattr(limit_state, "clearances", None), "contact", None) is not None:
        raise ReliabilityError(
            f"{what} take the random contact model's layout (one angle per joint); this limit "
            "state has loaded contact (pinclear.loads): its payload-mass sensitivity is "
            "pinclear.loads.dpf_dmass"
        )


def _estimate(method, mean, se, n, n_samples, seed, start, details) -> SensitivityEstimate:
    """Unpack ``[p_f, e_max, cov, scales (n), means (5n)]`` into the result."""
    return SensitivityEstimate(
        method=method,
        p_f=float(mean[0]),
        std_error=float(se[0]),
        dmean=mean[3 + n :].reshape(n, 5),
        dmean_se=se[3 + n :].reshape(n, 5),
        dscale=mean[3 : 3 + n].copy(),
        dscale_se=se[3 : 3 + n].copy(),
        dcov=float(mean[2]),
        dcov_se=float(se[2]),
        demax=float(mean[1]),
        demax_se=float(se[1]),
        n_samples=n_samples,
        seed=seed,
        seconds=time.perf_counter() - start,
        details=details,
    )


def perturbed(limit_state, means: np.ndarray | None = None, cov: np.ndarray | None = None):
    """A copy of a :class:`~pinclear.limit_state.ClearanceLimitState` with other clearance
    means ``(n, 5)`` and/or covs ``(n,)`` (same error map, e_max and component)."""
    res = limit_state.clearances
    new = replace(
        res,
        means=res.means if means is None else np.asarray(means, float),
        cov=res.cov if cov is None else np.asarray(cov, float),
    )
    return replace(limit_state, error_model=replace(limit_state.error_model, clearances=new))
