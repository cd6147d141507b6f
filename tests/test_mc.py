"""Monte Carlo p_f: agreement with a much larger run, reproducibility, chunk
invariance, the batched path, and the exact nonlinear kinematics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pinclear.clearance import ClearanceSpec
from pinclear.errors import InvalidParameterError, ReliabilityError
from pinclear.mechanisms.serial import clearance_limit_state
from pinclear.mechanisms.serial.propagation import exact_errors
from pinclear.reliability import estimate
from pinclear.reliability.mc import monte_carlo, monte_carlo_batch

Q = [0.3, -1.0, -1.2]


@pytest.fixture(scope="module")
def ls3r(robot_3r):
    return clearance_limit_state(robot_3r.model, robot_3r.data, Q, "ee")


def test_small_run_is_within_its_interval_of_a_much_larger_run(ls3r):
    big = monte_carlo(ls3r, n_samples=2_000_000, seed=11)
    for seed in (1, 2, 3):
        small = monte_carlo(ls3r, n_samples=20_000, seed=seed)
        se = math.hypot(small.std_error, big.std_error)
        assert abs(small.p_f - big.p_f) < 4.5 * se
        assert small.ci95[0] < small.p_f < small.ci95[1]


def test_same_seed_same_answer_and_chunking_is_invisible(ls3r):
    a = monte_carlo(ls3r, n_samples=50_000, seed=5)
    b = monte_carlo(ls3r, n_samples=50_000, seed=5, chunk_size=777)
    c = monte_carlo(ls3r, n_samples=50_000, seed=6)
    assert a.p_f == b.p_f and a.extras["failures"] == b.extras["failures"]
    assert a.p_f != c.p_f
    rng = np.random.default_rng(5)
    d = monte_carlo(ls3r, n_samples=50_000, rng=rng)
    assert d.p_f == a.p_f and d.seed is None


def test_counts_failures_by_the_definition(ls3r):
    """Independent count: draw the same normals, build screws by hand, apply M."""
    res = monte_carlo(ls3r, n_samples=30_000, seed=9)
    u = np.random.default_rng(9).standard_normal((30_000, ls3r.dim))
    cl = ls3r.clearances
    p = cl.means * (1 + cl.cov[:, None] * u.reshape(-1, 3, 5))
    c, s = np.cos(p[..., 2]), np.sin(p[..., 2])
    de = np.stack(
        [p[..., 1] * c, p[..., 1] * s, p[..., 0], p[..., 3] * c, p[..., 3] * s, p[..., 4]], -1
    ).reshape(len(u), -1)
    dp_t = de @ ls3r.error_model.matrix[3:].T
    assert res.extras["failures"] == int(np.sum(np.linalg.norm(dp_t, axis=1) > 1e-3))


def test_linear_map_p_f_agrees_with_exact_kinematics(robot_3r, ls3r):
    """Same samples through the nonlinear chain: the linearisation changes p_f by far less
    than its Monte Carlo error."""
    n = 100_000
    u = np.random.default_rng(3).standard_normal((n, ls3r.dim))
    screws = ls3r.clearances.screws(u)
    exact = exact_errors(robot_3r.model, robot_3r.data, Q, "ee", screws)[:, 3:]
    lin = ls3r.errors(u)
    f_exact = np.linalg.norm(exact, axis=1) > 1e-3
    f_lin = np.linalg.norm(lin, axis=1) > 1e-3
    p = f_lin.mean()
    assert abs(int(f_exact.sum()) - int(f_lin.sum())) < 0.5 * math.sqrt(n * p * (1 - p))
    assert np.sum(f_exact != f_lin) < 0.5 * math.sqrt(n * p * (1 - p))


def test_target_cov_stops_when_reached(ls3r):
    res = monte_carlo(ls3r, target_cov=0.02, seed=1, chunk_size=4096)
    assert res.cov <= 0.02
    # one chunk earlier (same samples) the target was not yet met
    earlier = monte_carlo(ls3r, n_samples=res.n_samples - 4096, seed=1)
    assert earlier.cov > 0.02
    capped = monte_carlo(ls3r, target_cov=1e-4, max_samples=10_000, seed=1)
    assert capped.n_samples == 10_000 and not capped.diagnostics.trusted
    assert any("not reached" in w for w in capped.diagnostics.warnings)


def test_zero_failures_give_a_bound_not_a_claim(robot_3r):
    ls = clearance_limit_state(robot_3r.model, robot_3r.data, Q, "ee", e_max=1.0)
    res = monte_carlo(ls, n_samples=1000, seed=0)
    assert res.p_f == 0.0 and res.ci95[1] > 0.0 and not res.diagnostics.trusted


def test_batch_equals_per_pose_with_the_same_numbers(robot_3r):
    model, data = robot_3r.model, robot_3r.data
    qs = [Q, [0.0, -0.5, 0.3], [1.0, 0.2, -0.8]]
    states = [clearance_limit_state(model, data, q, "ee") for q in qs]
    batch = monte_carlo_batch(states, n_samples=40_000, seed=4, chunk_size=3000)
    for ls, b in zip(states, batch, strict=True):
        assert monte_carlo(ls, n_samples=40_000, seed=4).extras["failures"] == b.extras["failures"]


def test_batch_records_each_limit_states_spec(robot_3r):
    """monte_carlo_batch is not run through estimate(): it attaches the specs itself."""
    model, data = robot_3r.model, robot_3r.data
    spec = ClearanceSpec().with_cov(0.25)
    states = [clearance_limit_state(model, data, q, "ee", spec) for q in (Q, [0.0, -0.5, 0.3])]
    for res in monte_carlo_batch(states, n_samples=500, seed=1):
        assert res.clearance is spec


def test_mc_through_estimate_records_the_spec(ls3r):
    assert monte_carlo(ls3r, n_samples=100, seed=0).clearance is None  # the method does not
    assert estimate(ls3r, "mc", n_samples=100, seed=0).clearance == ClearanceSpec()


def test_needs_the_error_vector(ls3r):
    class ValueOnly:
        dim, e_max, clearance = 15, 1e-3, None

        def value(self, u):
            return np.ones(len(u))

    with pytest.raises(ReliabilityError, match=r"'mc' needs .*lacks \['component', 'errors'\]"):
        monte_carlo(ValueOnly(), n_samples=10)
    with pytest.raises(ReliabilityError, match="LinearLimitState"):
        monte_carlo_batch([ls3r, ValueOnly()], n_samples=10)


def test_batch_rejects_mixed_models(robot_3r):
    model, data = robot_3r.model, robot_3r.data
    a = clearance_limit_state(model, data, Q, "ee")
    b = clearance_limit_state(model, data, Q, "ee", e_max=2e-3)
    with pytest.raises(ReliabilityError, match="one clearance model"):
        monte_carlo_batch([a, b])
    with pytest.raises(ReliabilityError):
        monte_carlo_batch([])


@pytest.mark.parametrize(
    "kw",
    [
        {"n_samples": 0},
        {"n_samples": 10, "target_cov": 0.1},
        {"target_cov": 2.0},
        {"target_cov": float("nan")},
        {"max_samples": 0},
        {"seed": -1},
        {"chunk_size": 0},
    ],
)
def test_bad_options(ls3r, kw):
    with pytest.raises(InvalidParameterError):
        monte_carlo(ls3r, **kw)
