"""The exact conditional method against plain Monte Carlo and independent quadrature."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.stats import norm

from pinclear.clearance import ClearanceSpec
from pinclear.errors import InvalidParameterError, ReliabilityError
from pinclear.limit_state import ClearanceLimitState, LinearErrorModel
from pinclear.mechanisms.serial import clearance_limit_state
from pinclear.reliability import estimate
from pinclear.reliability.exact import conditional_exact, conditional_log_pf
from pinclear.reliability.gchisq import ball_exceedance
from pinclear.reliability.mc import monte_carlo

Q_3R = np.array([0.3, -1.0, -1.2])


def _ls(robot, q, frame, **kw):
    return clearance_limit_state(robot.model, robot.model.createData(), np.asarray(q), frame, **kw)


def _agree(exact, mc, k=4.5):
    se = math.hypot(exact.std_error, mc.std_error)
    assert abs(exact.p_f - mc.p_f) < k * se, (exact.p_f, mc.p_f, se)


@pytest.mark.parametrize(
    "q, e_max, component",
    [
        (Q_3R, 1e-3, "translation"),
        (Q_3R, 1.3e-3, "translation"),
        ((1.0, -0.4, 0.9), 8e-4, "translation"),
        (Q_3R, 3e-3, "rotation"),
    ],
)
def test_matches_monte_carlo_on_paper_3r(robot_3r, q, e_max, component):
    ls = _ls(robot_3r, q, "ee", e_max=e_max, component=component)
    mc = monte_carlo(ls, n_samples=300_000, seed=1)
    ex = conditional_exact(ls, target_cov=0.01, seed=2)
    assert ex.method == "exact" and ex.component == component
    assert ex.std_error <= 0.0125 * ex.p_f
    _agree(ex, mc)


def test_matches_monte_carlo_on_ur5(robot_ur5):
    q = (0.2, -1.3, 1.6, -0.8, 1.57, 0.3)
    ls = _ls(robot_ur5, q, "tool0", e_max=3e-3)
    mc = monte_carlo(ls, n_samples=300_000, seed=3)
    ex = conditional_exact(ls, seed=4)
    assert ex.diagnostics.details["n_angles_dim"] == 6
    _agree(ex, mc)


def test_actuator_errors_enter_the_conditional_covariance(robot_3r):
    """A hand-built model with actuator errors: exact vs Monte Carlo."""
    base = _ls(robot_3r, Q_3R, "ee")
    spec = ClearanceSpec(sigma_q=2e-4)
    res = spec.resolve(["joint1", "joint2", "joint3"], actuated_names=["joint1", "joint2"])
    act = np.random.default_rng(0).standard_normal((6, 2)) * 0.5
    model = LinearErrorModel(matrix=base.error_model.matrix, clearances=res, actuator_matrix=act)
    ls = ClearanceLimitState(model, e_max=1.1e-3)
    # the conditional covariance really contains the actuator part
    _, cov_with = ls.conditional_gaussian(np.zeros((1, 3)))
    _, cov_without = base.conditional_gaussian(np.zeros((1, 3)))
    a = act[3:] * 2e-4
    np.testing.assert_allclose(cov_with[0] - cov_without[0], a @ a.T, rtol=1e-10, atol=1e-22)
    mc = monte_carlo(ls, n_samples=300_000, seed=5)
    ex = conditional_exact(ls, seed=6)
    _agree(ex, mc)


def test_conditional_tail_is_the_monte_carlo_tail_given_the_angles(robot_3r):
    """Fix the angles, sample the other 12 normals: the indicator mean is p(a)."""
    ls = _ls(robot_3r, Q_3R, "ee")
    angle_u = np.array([[0.4, -1.1, 0.7]])
    p = float(np.exp(conditional_log_pf(ls, angle_u)[0]))
    rng = np.random.default_rng(8)
    n = 400_000
    u = rng.standard_normal((n, ls.dim))
    u[:, ls.angle_indices] = angle_u
    hits = np.mean(ls.e_t(u) > ls.e_max)
    assert abs(hits - p) < 4.5 * math.sqrt(p * (1 - p) / n)


def _tensor_trapezoid_pf(ls, h=0.4, half_width=6.4):
    """Independent reference: tensor trapezoidal rule over the 3 angle normals.

    The conditional tail is smooth and the Gaussian weight makes the integrand decay
    fast, so the trapezoidal rule on a fine grid converges exponentially (checked
    during development: h = 0.3 and 0.2 agree to 3e-6 at p_f ~ 7.5e-7).
    """
    x = np.arange(-half_width, half_width + 1e-9, h)
    total = 0.0
    for x0 in x:
        grid = np.stack(np.meshgrid([x0], x, x, indexing="ij"), -1).reshape(-1, 3)
        lp = conditional_log_pf(ls, grid, rtol=1e-8)
        total += np.sum(np.exp(lp - 0.5 * np.sum(grid * grid, axis=1)))
    return total * h**3 / (2 * math.pi) ** 1.5


_GRID_REFS: dict = {}


def _grid_ref(robot, e_max):
    """The tensor-trapezoid reference at the paper 3R pose, computed once per level."""
    if e_max not in _GRID_REFS:
        _GRID_REFS[e_max] = _tensor_trapezoid_pf(_ls(robot, Q_3R, "ee", e_max=e_max))
    return _GRID_REFS[e_max]


@pytest.mark.parametrize("e_max", [1.8e-3, 2.0e-3])
def test_rare_event_matches_tensor_quadrature(robot_3r, e_max):
    """p_f ~ 1e-6 and ~ 1e-8 at the 3R pose, with importance sampling on the angles."""
    ls = _ls(robot_3r, Q_3R, "ee", e_max=e_max)
    ref = _grid_ref(robot_3r, e_max)
    ex = conditional_exact(ls, seed=7)
    assert ex.diagnostics.details["proposal"] == "mixture"
    assert ex.cov <= 0.0125
    assert abs(ex.p_f - ref) < 4.5 * ex.std_error, (ex.p_f, ref, ex.std_error)
    assert 1e-9 < ex.p_f < 1e-5
    assert ex.ci95[0] <= ex.p_f <= ex.ci95[1]
    assert ex.beta == pytest.approx(-norm.ppf(ex.p_f))


def test_conditional_law_repeats_with_the_angle_period(robot_3r, robot_ur5):
    """g = gamma (1 + cov u) enters through cos and sin: period 2 pi / (gamma cov) in u."""
    rng = np.random.default_rng(3)
    for robot, q in ((robot_3r, Q_3R), (robot_ur5, (0.3, -1.2, 1.5, -0.8, 1.2, 0.4))):
        ls = _ls(robot, q, robot.default_frame)
        periods = ls.angle_periods
        np.testing.assert_allclose(periods, 2.0 * math.pi / (math.pi / 3.0))  # paper: 6
        a = rng.standard_normal((50, periods.size))
        mean, cov = ls.conditional_gaussian(a)
        for j in range(periods.size):
            shifted = a.copy()
            shifted[:, j] -= periods[j]
            mean_s, cov_s = ls.conditional_gaussian(shifted)
            np.testing.assert_allclose(mean_s, mean, rtol=1e-9, atol=1e-18)
            np.testing.assert_allclose(cov_s, cov, rtol=1e-9, atol=1e-24)
    spec = ClearanceSpec().with_cov(0.0)
    ls0 = clearance_limit_state(robot_3r.model, robot_3r.model.createData(), Q_3R, "ee", spec)
    assert np.all(np.isinf(ls0.angle_periods))


def test_tight_target_honest_where_a_periodic_image_mode_is_small(robot_3r):
    """Pose (0, -90, 35) deg: a mode holding ~0.5% of p_f is the period-6 image of the
    main one in u_2; proposals that missed it were ~0.6% low at a claimed 0.1% (7 SE).
    With the images added, 8 seeds at 0.1% all sit within 4 SE of the quadrature."""
    ls = _ls(robot_3r, np.radians([0.0, -90.0, 35.0]), "ee")
    ref = _tensor_trapezoid_pf(ls)
    for seed in range(1000, 1008):
        ex = conditional_exact(ls, target_cov=0.001, seed=seed)
        assert abs(ex.p_f - ref) < 4.0 * ex.std_error, (seed, ex.p_f, ref, ex.std_error)


def test_mirror_image_mode_on_ur5(robot_ur5):
    """UR5, p_f ~ 9e-8: a mode is the mirror u_6 -> -u_6 of the main one and the pilots
    miss it (proposals without it were up to 5 standard errors low at 1% against a 2M
    run, and took up to 1.2 s). Consistency across sizes: each of 10 seeds at 1% and
    their mean sit within 4 standard errors of a run 26x larger (256k angle samples)."""
    ls = _ls(robot_ur5, (0.3, -1.2, 1.5, -0.8, 1.2, 0.4), robot_ur5.default_frame, e_max=6e-3)
    ref = conditional_exact(ls, seed=4242, n_samples=262_144)
    runs = [conditional_exact(ls, seed=seed) for seed in range(10)]
    for ex in runs:
        assert abs(ex.p_f - ref.p_f) < 4.0 * math.hypot(ex.std_error, ref.std_error), (
            ex.seed,
            ex.p_f,
            ref.p_f,
            ex.std_error,
        )
    mean = np.mean([ex.p_f for ex in runs])
    se_mean = math.hypot(math.sqrt(sum(ex.std_error**2 for ex in runs)) / len(runs), ref.std_error)
    assert abs(mean - ref.p_f) < 4.0 * se_mean, (mean, ref.p_f, se_mean)


def test_symmetry_images_add_the_mirror_and_the_periodic_image():
    """A synthetic log p with a mirror-symmetric pair of peaks in u_0, period 6 in u_1:
    from one mode, the mirror is added exactly and the periodic image next to the true
    second mode (found by scipy), with h evaluated there, not modelled."""
    from scipy.optimize import minimize

    from pinclear.reliability.exact.proposal import symmetry_images

    def log_p(a):
        wrap = 4.0 * (1.0 - np.cos(np.pi * (a[:, 1] - 2.5) / 3.0))
        return np.logaddexp(-2.0 * ((a[:, 0] - 1.5) ** 2 + wrap), -2.0 * ((a[:, 0] + 1.5) ** 2 + wrap))

    def h(a):  # log p + log of the standard normal density in 2-D
        return float(log_p(a[None])[0] - 0.5 * a @ a - math.log(2.0 * math.pi))

    mode = minimize(lambda a: -h(a), np.array([1.2, 2.0])).x
    eps = 1e-4
    e = np.eye(2) * eps
    hess = np.array(
        [
            [
                (
                    h(mode + e[i] + e[j])
                    - h(mode + e[i] - e[j])
                    - h(mode - e[i] + e[j])
                    + h(mode - e[i] - e[j])
                )
                / (4 * eps**2)
                for j in range(2)
            ]
            for i in range(2)
        ]
    )
    rows = []  # rows of every log_p call

    def counted(a):
        rows.append(a.shape[0])
        return log_p(a)

    modes, hvals, _ = symmetry_images(
        counted, mode[None], np.array([h(mode)]), -hess[None], np.array([np.inf, 6.0])
    )
    added = modes[1:]
    assert sum(rows) >= added.shape[0] >= 2
    mirror = mode * np.array([-1.0, 1.0])
    assert np.min(np.linalg.norm(added - mirror, axis=1)) < 1e-9
    image = minimize(lambda a: -h(a), mode + np.array([0.0, -6.0])).x  # the true image mode
    assert np.min(np.linalg.norm(added - image, axis=1)) < 0.1
    np.testing.assert_allclose(hvals[1:], [h(a) for a in added], rtol=1e-12)
    # without a period only mirrors come
    modes0, _, _ = symmetry_images(log_p, mode[None], np.array([h(mode)]), -hess[None], None)
    mirrors = mode[None] * (1.0 - 2.0 * np.eye(2))
    assert modes0.shape[0] > 1
    assert all(np.min(np.linalg.norm(mirrors - a, axis=1)) < 1e-12 for a in modes0[1:])


@pytest.mark.parametrize("e_max", [1.1e-3, 1.38e-3, 1.8e-3])
def test_control_variate_is_unbiased_over_seeds(robot_3r, e_max):
    """p_f ~ 1e-2, 1e-3, 1e-6: the mean of 8 independent estimates hits the quadrature."""
    ls = _ls(robot_3r, Q_3R, "ee", e_max=e_max)
    ref = _grid_ref(robot_3r, e_max)
    runs = [conditional_exact(ls, n_samples=1024, seed=s) for s in range(8)]
    assert all(r.diagnostics.details["control_variate"] for r in runs)
    est = np.array([r.p_f for r in runs])
    se_mean = est.std(ddof=1) / math.sqrt(est.size)
    assert abs(est.mean() - ref) < 4.5 * se_mean, (est.mean(), ref, se_mean)
    # and each run's own standard error is of the size of the observed spread
    reported = np.sqrt(np.mean([r.std_error**2 for r in runs]))
    assert 0.4 < reported / est.std(ddof=1) < 2.5


def test_control_variate_stays_exact_with_a_poor_approximation(robot_3r, monkeypatch):
    """Distort the saddle-point tail (30% and oscillating): the estimate is still right.

    The approximation only enters through E[w SPA] + E[w (p - SPA)], so a wrong one
    must cost variance, never accuracy.
    """
    import pinclear.reliability.exact.tails as tails_module

    true_spa = tails_module.log_spa_rows

    def distorted(mean, cov, radius):
        return true_spa(mean, cov, radius) + 0.3 + 0.3 * np.sin(7.0 * mean[:, 0] / radius)

    monkeypatch.setattr(tails_module, "log_spa_rows", distorted)
    for e_max in (1.38e-3, 1.8e-3):
        ls = _ls(robot_3r, Q_3R, "ee", e_max=e_max)
        ref = _grid_ref(robot_3r, e_max)
        ex = conditional_exact(ls, seed=3)
        d = ex.diagnostics.details
        assert d["control_variate"] and abs(d["cv_correction_term"]) > 0.1 * ex.p_f
        assert abs(ex.p_f - ref) < 4.5 * ex.std_error, (ex.p_f, ref, ex.std_error)


def test_control_variate_on_and_off_agree(robot_3r):
    ls = _ls(robot_3r, Q_3R, "ee", e_max=1.38e-3)
    on = conditional_exact(ls, seed=5)
    off = conditional_exact(ls, seed=6, control_variate=False)
    d_on, d_off = on.diagnostics.details, off.diagnostics.details
    assert d_on["control_variate"] and not d_off["control_variate"]
    _agree(on, off)
    # the split: many cheap saddle-point tails, few exact ones, almost perfectly correlated
    assert d_on["n_exact_tails"] == d_on["cv_exact_samples"] >= 16
    assert d_on["n_spa_tails"] > 10 * d_on["n_exact_tails"]
    assert d_on["cv_correlation"] > 0.999
    assert on.n_evaluations == d_on["n_exact_tails"] + d_on["n_spa_tails"]
    assert d_off["n_exact_tails"] == off.n_samples
    assert abs(d_on["cv_spa_term"] + d_on["cv_correction_term"] - on.p_f) < 1e-12 * on.p_f
    with pytest.raises(InvalidParameterError, match="control_variate"):
        conditional_exact(ls, control_variate="yes")


def test_importance_on_and_off_agree(robot_3r):
    ls = _ls(robot_3r, Q_3R, "ee", e_max=1.5e-3)
    on = conditional_exact(ls, importance="on", seed=1)
    off = conditional_exact(ls, importance="off", sampler="random", n_samples=30_000, seed=2)
    assert on.diagnostics.details["proposal"] == "mixture"
    assert off.diagnostics.details["proposal"] == "nominal"
    _agree(on, off)


def test_fixed_angles_isotropic_closed_form():
    """A stub limit state whose conditional law is isotropic and angle-free: ncx2.sf."""
    from scipy.stats import ncx2

    class Stub:
        e_max = 1.0
        dim = 10
        clearance = None
        component = "translation"
        angle_indices = np.array([2, 7])
        angle_periods = np.array([np.inf, np.inf])  # p does not depend on the angles
        sigma = 0.1
        mean = np.array([0.3, 0.0, 0.0])

        def value(self, u):  # part of the protocol; the exact method never calls it
            raise AssertionError("value(u) called")

        def conditional_gaussian(self, angle_u):
            n = np.atleast_2d(angle_u).shape[0]
            return (np.broadcast_to(self.mean, (n, 3)), np.broadcast_to(self.sigma**2 * np.eye(3), (n, 3, 3)))

    stub = Stub()
    ref = ncx2.sf((stub.e_max / stub.sigma) ** 2, 3, (0.3 / stub.sigma) ** 2)
    assert 1e-13 < ref < 1e-10
    ex = conditional_exact(stub, n_samples=64, importance="off")
    assert ex.p_f == pytest.approx(ref, rel=1e-6)
    assert ex.std_error <= 1e-12 * ex.p_f
    assert float(ball_exceedance(stub.mean, stub.sigma**2 * np.eye(3), 1.0)) == pytest.approx(ref, rel=1e-6)


def test_same_seed_same_answer(robot_3r):
    ls = _ls(robot_3r, Q_3R, "ee", e_max=1.6e-3)
    a = conditional_exact(ls, seed=12)
    b = conditional_exact(ls, seed=12)
    c = conditional_exact(ls, seed=13)
    assert a.p_f == b.p_f and a.std_error == b.std_error and a.n_evaluations == b.n_evaluations
    assert a.p_f != c.p_f
    g = conditional_exact(ls, rng=np.random.default_rng(12))
    assert g.seed is None and g.p_f == a.p_f


def test_registered_and_reports(robot_3r):
    ls = _ls(robot_3r, Q_3R, "ee")
    res = estimate(ls, "exact", seed=0)
    assert res.method == "exact"
    assert res.n_evaluations >= res.n_samples > 0
    d = res.to_dict()
    assert d["diagnostics"]["details"]["proposal"] in ("nominal", "mixture")
    assert res.diagnostics.details["ess_estimator"] > 50


def test_needs_conditional_structure():
    class Plain:
        e_max = 1e-3

        def value(self, u):
            return np.ones(len(u))

    with pytest.raises(ReliabilityError, match="conditional-Gaussian.*'mc'"):
        conditional_exact(Plain())


@pytest.mark.parametrize(
    "options, match",
    [
        ({"target_cov": 0.0}, "target_cov"),
        ({"n_samples": 1}, "n_samples"),
        ({"max_samples": 8}, "max_samples"),
        ({"n_pilot": 8}, "n_pilot"),
        ({"importance": "maybe"}, "importance"),
        ({"sampler": "halton"}, "sampler"),
        ({"n_replicates": 1}, "n_replicates"),
        ({"rtol": 0.5}, "rtol"),
        ({"seed": -1}, "seed"),
    ],
)
def test_invalid_options(robot_3r, options, match):
    ls = _ls(robot_3r, Q_3R, "ee")
    with pytest.raises(InvalidParameterError, match=match):
        conditional_exact(ls, **options)


def test_target_not_reached_warns(robot_3r):
    ls = replace(_ls(robot_3r, Q_3R, "ee"), e_max=1.2e-3)
    res = conditional_exact(ls, target_cov=1e-4, max_samples=2048, importance="off")
    assert not res.diagnostics.trusted
    assert any("not reached" in w for w in res.diagnostics.warnings)


def test_strata_store_finds_every_point_by_replicate_component_and_rank():
    """The flat RQMC store: points appended in uneven batches are found again by
    (replicate, component, rank), and the per-group means are the plain means."""
    from pinclear.reliability.exact.rqmc import Strata

    n_rep, n_comp = 3, 4
    store = Strata(n_rep, n_comp, 3)
    ranks = np.zeros(n_comp, dtype=int)
    for comps, adds in (([0, 1, 2, 3], [2, 1, 3, 1]), ([1, 3], [2, 4]), ([0, 2], [1, 1])):
        rows = []
        for k, d in zip(comps, adds, strict=True):
            for r in range(n_rep):  # replicate-major within a component, as conditional_exact
                for i in range(ranks[k], ranks[k] + d):
                    rows.append((r, k, i))
            ranks[k] += d
        a = np.array(rows, dtype=float)
        store.add(comps, adds, a, np.zeros(len(rows)), np.zeros(len(rows)))
    np.testing.assert_array_equal(store.counts, ranks)
    for r in range(n_rep):
        for k in range(n_comp):
            i = np.arange(ranks[k])
            pos = store.positions(np.full(i.size, r), np.full(i.size, k), i)
            np.testing.assert_array_equal(
                store.a[pos], np.column_stack([np.full(i.size, r), np.full(i.size, k), i])
            )
    values = np.random.default_rng(0).random(store.a.shape[0])
    means = store.means(values)
    for r in range(n_rep):
        for k in range(n_comp):
            sel = (store.a[:, 0] == r) & (store.a[:, 1] == k)
            assert means[r, k] == pytest.approx(values[sel].mean(), rel=1e-12)


def test_common_option_names_through_estimate(robot_3r):
    """The method contract: n_samples / max_samples are the exact method's sample counts."""
    ls = _ls(robot_3r, Q_3R, "ee")
    res = estimate(ls, "exact", n_samples=2000, seed=1)
    assert res.n_samples == 2016  # rounded up to a multiple of the 32 replicates
    capped = estimate(ls, "exact", target_cov=1e-5, max_samples=4096, seed=1)
    assert capped.n_samples <= 4096 and not capped.diagnostics.trusted
    assert any("raise max_samples" in w for w in capped.diagnostics.warnings)


# --- many angles (issue 14): one Sobol' base scrambled per replicate and stratum, the
# mixture density from quadratic features; checked against references that share
# neither (plain Monte Carlo; pseudo-random angles; importance sampling).
PANDA_Q = np.array([0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8])


@pytest.fixture(scope="module")
def panda_ls(robot_panda):
    return clearance_limit_state(robot_panda.model, robot_panda.data, PANDA_Q, "panda_hand_tcp")


def test_panda_1e3_matches_large_monte_carlo(panda_ls):
    ls = replace(panda_ls, e_max=3.955e-3)  # p_f ~ 1e-3
    ex = conditional_exact(ls, target_cov=0.01, seed=3)
    mc = monte_carlo(ls, n_samples=2_000_000, seed=4)  # binomial SE ~2.2%
    assert ex.diagnostics.trusted
    assert abs(ex.p_f - mc.p_f) < 4.0 * math.hypot(ex.std_error, mc.std_error)


def test_panda_1e6_matches_importance_sampling(panda_ls):
    ls = replace(panda_ls, e_max=5.207e-3)  # p_f ~ 1e-6: out of reach of plain MC
    ex = conditional_exact(ls, target_cov=0.01, seed=3)
    ref = estimate(ls, "is", target_cov=0.03, seed=4, max_samples=2_000_000)
    assert ex.diagnostics.trusted and ref.diagnostics.trusted
    assert abs(ex.p_f - ref.p_f) < 4.0 * math.hypot(ex.std_error, ref.std_error)


def test_ur5_1e6_sobol_matches_pseudo_random_angles(robot_ur5):
    q = np.array([0.3, -1.2, 1.5, -0.8, 1.2, 0.4])
    ls = clearance_limit_state(robot_ur5.model, robot_ur5.data, q, "tool0", e_max=5.704e-3)
    ex = conditional_exact(ls, target_cov=0.01, seed=3)
    ref = conditional_exact(ls, target_cov=0.01, seed=4, sampler="random", control_variate=False)
    assert ex.diagnostics.trusted and 5e-7 < ex.p_f < 2e-6
    assert abs(ex.p_f - ref.p_f) < 4.0 * math.hypot(ex.std_error, ref.std_error)


def test_sobol_scramble_matches_a_per_bit_reference():
    """The vectorised scramble (one gather, XOR-reduce) against the linear matrix scramble
    written out bit by bit for single points: output bit b' of coordinate d is the parity
    of (mask of every input bit set) plus the shift, before the jitter inside the cell."""
    from scipy.stats import qmc

    from pinclear.reliability.exact.rqmc import _BITS, Uniforms

    dim, blocks, reps = 5, 4, 3
    uni = Uniforms(dim, blocks, reps, "sobol", np.random.default_rng(8), max_rows=4000)
    got = uni.rows([0, 2, 3], [0, 5, 300], [7, 40, 301])  # 7 + 35 + 1 rows per replicate
    cells = np.floor(got * 2.0**uni.bits).astype(np.int64)
    base = qmc.Sobol(dim, scramble=False, bits=_BITS).random(512)
    ints = np.rint(base * 2.0**_BITS).astype(np.int64) >> (_BITS - uni.bits)
    row = 0
    for k, lo, hi in ((0, 0, 7), (2, 5, 40), (3, 300, 301)):
        for r in range(reps):
            for i in range(lo, hi):
                for d in range(dim):
                    y = int(uni.shift[k, r, d])
                    for b in range(uni.bits):
                        if (int(ints[i, d]) >> b) & 1:
                            y ^= int(uni.masks[k, b, r, d])
                    assert cells[row, d] == y, (k, r, i, d)
                row += 1
    assert row == got.shape[0]
    # every point is uniform: the jitter stays inside its cell
    assert np.all((got >= 0.0) & (got < 1.0))


def test_growth_step_follows_the_predicted_size():
    """The next size per replicate: the ladder, or the size the error predicts (a multiple
    of 8, at least 8 more), never more than the ladder."""
    from pinclear.reliability.exact.estimator import _Estimate, _grown
    from pinclear.reliability.exact.rqmc import next_size

    far = _Estimate(1.0, 0.05, {})  # 5x the target 0.01: 25x the points
    assert _grown(128, far, 0.01) == next_size(128) == 192
    near = _Estimate(1.0, 0.0105, {})  # 1.05x: 1.1025 x 192 = 211.7 -> 216
    assert _grown(192, near, 0.01) == 216
    just = _Estimate(1.0, 0.01001, {})
    assert _grown(64, just, 0.01) == 72
    assert _grown(64, _Estimate(0.0, 0.0, {}), 0.01) == next_size(64)


def test_error_bar_honest_near_the_5r_type_ii_singularity():
    """Near the 5R's type II the failure mass in the angles has a broad ridge (near
    ``u_j = +-P_j / 2``) that no mode's Laplace component covers: without the centred
    wide component (``wide="auto"``) the reported standard errors were ~3x too small
    (sum of z^2 over these 24 seeds 241). Reference: the mean of 16 runs to 0.1% (0.5-1M
    angle samples each), 0.0030505 +- 1e-6; the sum of 24 z^2 must fall within the
    chi-square(24) 0.1%-99.9% range."""
    from scipy.stats import chi2

    from pinclear.mechanisms import load_mechanism
    from pinclear.mechanisms.nonlinear import nonlinear_limit_state

    mech = load_mechanism("paper_5r", e_max=1.5e-3)
    ls = nonlinear_limit_state(mech, mech.pose([1.4065, 1.7351]).q).linear
    z = []
    for seed in range(24):
        r = estimate(ls, "exact", target_cov=0.01, seed=seed)
        z.append((r.p_f - 0.0030505) / r.std_error)
    assert chi2.ppf(0.001, 24) < np.sum(np.square(z)) < chi2.ppf(0.999, 24)
