"""The batched common-random-number kernel against the per-pose Monte Carlo."""

import numpy as np
import pinocchio as pin
import pytest

from pinclear.errors import ReliabilityError
from pinclear.mechanisms.serial import SerialMechanism
from pinclear.paper.models import paper_3r_urdf
from pinclear.reliability.batch import batch_failure_counts
from pinclear.reliability.mc import monte_carlo
from pinclear.workspace import JointBox


@pytest.fixture(scope="module")
def states():
    model = pin.buildModelFromXML(paper_3r_urdf())
    mech = SerialMechanism(model, "ee", e_max=5e-4)
    q = JointBox(n=(1, 5, 6)).quadrature(model=model, frame="ee")
    return mech.limit_states(q.configurations)


@pytest.mark.parametrize("kernel", ["quadratic", "linear"])
def test_float64_batch_equals_per_pose_monte_carlo(states, kernel):
    n = 20_000
    batch = batch_failure_counts(
        states, n_samples=n, seed=7, dtype=np.float64, kernel=kernel, block_samples=3000, block_poses=7
    )
    ref = [monte_carlo(ls, n_samples=n, seed=7).extras["failures"] for ls in states]
    assert batch.failures.sum() > 1000
    np.testing.assert_array_equal(batch.failures, ref)


def test_float32_counts_match_float64(states):
    n = 20_000
    b32 = batch_failure_counts(states, n_samples=n, seed=1)
    b64 = batch_failure_counts(states, n_samples=n, seed=1, dtype=np.float64)
    # only samples within ~1e-6 relative of the threshold can change side
    assert np.abs(b32.failures - b64.failures).sum() <= max(3, 1e-4 * b64.failures.sum())


def test_batch_means_error_matches_replications(states):
    """The batch-means SE of the weighted mean agrees with independent replications."""
    w = np.linspace(1.0, 2.0, len(states))
    means, ses = [], []
    for seed in range(12):
        c = batch_failure_counts(states, n_samples=4000, seed=100 + seed)
        m, se = c.weighted_mean(w)
        means.append(m)
        ses.append(se)
    spread = np.std(means, ddof=1)
    assert 0.5 * spread < np.mean(ses) < 2.0 * spread


def test_mixed_models_rejected(states):
    model = pin.buildModelFromXML(paper_3r_urdf())
    other = SerialMechanism(model, "ee", e_max=1e-3).limit_state_at(np.zeros(3))
    with pytest.raises(ReliabilityError, match="differs"):
        batch_failure_counts([states[0], other], n_samples=100)
    with pytest.raises(ReliabilityError):
        batch_failure_counts([], n_samples=100)
