"""The exact sensitivities' standard errors are honest (over 20 seeds, the errors against
a long run over the reported standard errors have a root mean square within the
chi-square spread of 20 values around 1); their points are the exact method's; and
``target_cov`` is met."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2

from pinclear.errors import InvalidParameterError
from pinclear.mechanisms import load_mechanism
from pinclear.reliability import estimate
from pinclear.reliability.sensitivity import exact_sensitivities

N_SEEDS = 20
#: Two-sided 99.9% band of the root mean square of 20 standard normals.
RMS_BAND = tuple(np.sqrt(chi2.ppf([0.0005, 0.9995], N_SEEDS) / N_SEEDS))


def _quantities(est, j, k):
    return (
        np.array([est.p_f, est.demax, est.dmean[j, k]]),
        np.array([est.std_error, est.demax_se, est.dmean_se[j, k]]),
    )


@pytest.mark.parametrize(
    ("name", "q", "e_max"),
    [
        ("paper_3r", [0.3, -1.0, -1.2], 1.5e-3),  # p_f ~ 2e-4: an importance mixture of strata
        ("ur5", [0.3, -1.2, 1.5, -0.3, 1.2, 0.1], 3e-3),  # p_f ~ 0.15: the nominal proposal
    ],
)
def test_exact_sensitivity_standard_errors_are_honest(name, q, e_max):
    mech = load_mechanism(name, e_max=e_max)
    ls = mech.limit_state_at(mech.pose(q).q)
    ref = exact_sensitivities(ls, n_samples=2**17, seed=12345)
    j, k = np.unravel_index(np.argmax(np.abs(ref.dmean / ref.dmean_se)), ref.dmean.shape)
    ref_v, ref_se = _quantities(ref, j, k)
    z = []
    for seed in range(N_SEEDS):
        v, se = _quantities(exact_sensitivities(ls, n_samples=1024, seed=seed), j, k)
        assert np.all(se > 0.0)
        z.append((v - ref_v) / np.hypot(se, ref_se))
    rms = np.sqrt(np.mean(np.square(z), axis=0))
    assert np.all((RMS_BAND[0] < rms) & (rms < RMS_BAND[1])), (rms, RMS_BAND)


def _ur5(e_max):
    mech = load_mechanism("ur5", e_max=e_max)
    return mech.limit_state_at(mech.pose([0.3, -1.2, 1.5, -0.3, 1.2, 0.1]).q)


def test_the_p_f_is_the_exact_methods_on_the_same_points():
    """Same seed, same angle points as ``estimate(ls, "exact")``: the two ``p_f`` differ
    only by their exact corrections (a 1e-5 relative term here), far inside one SE."""
    ls = _ur5(5e-3)
    ex = estimate(ls, "exact", n_samples=2048, seed=3)
    est = exact_sensitivities(ls, n_samples=2048, seed=3)
    assert est.n_samples == ex.n_samples and est.details["proposal"] == ex.diagnostics.details["proposal"]
    assert abs(est.p_f - ex.p_f) < 0.05 * ex.std_error
    assert abs(est.std_error / ex.std_error - 1.0) < 0.05


def test_target_cov_is_reached_and_agrees_with_the_exact_method():
    ls = _ur5(5e-3)
    est = exact_sensitivities(ls, target_cov=0.005, seed=1)
    assert est.details["reached"] and est.std_error <= 0.005 * est.p_f
    ref = estimate(ls, "exact", target_cov=0.002, seed=99)
    assert abs(est.p_f - ref.p_f) < 4.5 * np.hypot(est.std_error, ref.std_error)
    capped = exact_sensitivities(ls, target_cov=1e-5, max_samples=4096, seed=1)
    assert not capped.details["reached"] and capped.n_samples <= 4096
    with pytest.raises(InvalidParameterError, match="target_cov"):
        exact_sensitivities(ls, target_cov=1.5)
