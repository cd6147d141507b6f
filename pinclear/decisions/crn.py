"""Common-random-number ``p_f`` estimates that are smooth in the design.

Given the clearance angles the end-effector error is Gaussian (CONVENTIONS 8), so
``p_f = E_a[p(a)]`` with ``p(a)`` the conditional ball tail (the exact method's
identity, :mod:`pinclear.reliability.exact`). Fix the angle samples ``a_i`` (and their
importance weights ``w_i``) once: ``p_f ~ sum_i w_i p(a_i) / N`` is then a smooth
function of everything else the limit state depends on (clearance magnitudes, link
lengths, the pose), because ``p(a)`` is (its saddle-point approximation, used here, is
analytic in the conditional mean and covariance). This is what lets a gradient-based
optimiser (``scipy.optimize``) work on ``p_f``; an indicator average (plain Monte
Carlo on common numbers) is piecewise constant instead.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..limit_state import ClearanceLimitState
from ..reliability.exact.proposal import choose_proposal
from ..reliability.exact.tails import conditional_log_pf_spa

__all__ = ["AngleSamples", "scaled_limit_state"]


def scaled_limit_state(ls: ClearanceLimitState, rotation: np.ndarray, translation: np.ndarray):
    """The limit state with joint ``j``'s clearance magnitudes scaled.

    ``beta_z`` and ``beta_xy`` of joint ``j`` are multiplied by ``rotation[j]``, ``b_xy``
    and ``b_z`` by ``translation[j]``; the angle ``gamma`` and the covs are untouched
    (so each spread scales with its mean). The error map is reused as it is.
    """
    res = ls.clearances
    means = res.means.copy()
    means[:, [0, 1]] *= np.asarray(rotation, float)[:, None]
    means[:, [3, 4]] *= np.asarray(translation, float)[:, None]
    model = replace(ls.error_model, clearances=replace(res, means=means))
    return replace(ls, error_model=model)


@dataclass(frozen=True)
class AngleSamples:
    """Fixed angle samples ``(N, n)`` with log importance weights ``log(phi / q)``.

    Attributes:
        points: ``(N, n)`` standard normals of the clearance angles.
        log_weights: ``(N,)`` ``log(phi(a) / q(a))`` (zeros for nominal sampling).
        kind: ``"nominal"`` or ``"mixture"`` (the exact method's defensive mixture).
    """

    points: np.ndarray = field(repr=False)
    log_weights: np.ndarray = field(repr=False)
    kind: str = "nominal"

    @classmethod
    def nominal(cls, n_samples: int, n_angles: int, gen: np.random.Generator) -> AngleSamples:
        """``n_samples`` i.i.d. standard normal angle rows."""
        return cls(gen.standard_normal((n_samples, n_angles)), np.zeros(n_samples), "nominal")

    @classmethod
    def for_limit_state(cls, ls, n_samples: int, gen: np.random.Generator, *, n_pilot: int = 512):
        """Samples from the exact method's proposal for ``ls`` (a defensive mixture where
        the conditional tail is uneven, the nominal density otherwise).

        The mixture's weight ``phi / q`` is bounded (by 10), so the estimates stay
        unbiased with finite variance for designs near ``ls`` too.
        """
        n = ls.clearances.n_joints
        proposal = choose_proposal(
            lambda a: conditional_log_pf_spa(ls, a), n, n_pilot, "auto", gen, ls.angle_periods
        )
        if proposal.mixture is None:
            return cls.nominal(n_samples, n, gen)
        a = proposal.mixture.sample(gen, n_samples)
        return cls(a, proposal.mixture.log_weight(a, stacked=True), "mixture")

    @property
    def n_samples(self) -> int:
        """Number of angle rows."""
        return self.points.shape[0]

    def estimate(self, ls) -> tuple[float, float]:
        """``(p_f, std_error)`` of ``ls`` on these samples (saddle-point tails)."""
        terms = np.exp(conditional_log_pf_spa(ls, self.points) + self.log_weights)
        n = terms.size
        return float(terms.mean()), float(terms.std(ddof=1) / np.sqrt(n))
