"""Decisions (issue 11, parts 1 and 3): cost against baselines measured in the same run.

* sensitivity: all ``5n`` derivatives at one pose by score-function weights
  (``mc_sensitivities``) against one Monte Carlo ``p_f`` at the same sample count
  (target <= 2x) and against the baseline of ``5n`` central finite differences (``10n``
  Monte Carlo runs on common random numbers); the exact method's differentiated tails
  against one exact ``p_f`` at the same angle-sample count and against ``10n``
  conditional-tail evaluations per angle sample (its finite-difference baseline).
* task: 200 UR5 poses x 1e5 shared samples (target < 2 s), against 200 separate
  Monte Carlo runs of 1e5 samples (the per-pose baseline).

Timings are the best of a few repeats (the machine is shared and noisy).

    python benchmarks/bench_decisions.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from pinclear.decisions import task_reliability
from pinclear.mechanisms import load_mechanism
from pinclear.reliability import estimate
from pinclear.reliability.exact import conditional_log_pf
from pinclear.reliability.mc import monte_carlo
from pinclear.reliability.sensitivity import exact_sensitivities, mc_sensitivities, perturbed

POSES = {"paper_3r": ([0.3, -1.0, -1.2], 1e-3), "ur5": ([0.3, -1.2, 1.5, -0.3, 1.2, 0.1], 3e-3)}


def best_of(repeats, fn):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def _fd_mc(ls, n):
    res = ls.clearances
    for j in range(res.n_joints):
        for k in range(5):
            for sign in (1.0, -1.0):
                m = res.means.copy()
                m[j, k] *= 1.0 + 0.05 * sign
                monte_carlo(perturbed(ls, means=m), n_samples=n, seed=1)


def _fd_exact(ls, n):
    a = np.random.default_rng(0).standard_normal((n, ls.clearances.n_joints))
    res = ls.clearances
    for j in range(res.n_joints):
        for k in range(5):
            for sign in (1.0, -1.0):
                m = res.means.copy()
                m[j, k] *= 1.0 + 0.01 * sign
                conditional_log_pf(perturbed(ls, means=m), a)


def bench_sensitivity(name, repeats, n_mc, n_exact):
    q, e_max = POSES[name]
    mech = load_mechanism(name, e_max=e_max)
    ls = mech.limit_state_at(mech.pose(q).q)
    nj = ls.clearances.n_joints
    t_pf = best_of(repeats, lambda: monte_carlo(ls, n_samples=n_mc, seed=1))
    t_sens = best_of(repeats, lambda: mc_sensitivities(ls, n_samples=n_mc, seed=1))
    t_fd = best_of(1, lambda: _fd_mc(ls, n_mc))
    print(
        f"{name} mc, {n_mc} samples, {5 * nj} parameters: p_f {t_pf:.3f} s, sensitivities {t_sens:.3f} s "
        f"= {t_sens / t_pf:.2f}x one p_f (target <= 2x), {5 * nj} finite differences {t_fd:.2f} s "
        f"= {t_fd / t_sens:.1f}x the sensitivities"
    )
    t_ex = best_of(repeats, lambda: estimate(ls, "exact", n_samples=n_exact, seed=1))
    t_exs = best_of(repeats, lambda: exact_sensitivities(ls, n_samples=n_exact, seed=1))
    t_exfd = best_of(1, lambda: _fd_exact(ls, n_exact))
    print(
        f"{name} exact, {n_exact} angle samples: p_f {t_ex:.3f} s, sensitivities {t_exs:.3f} s "
        f"= {t_exs / t_ex:.1f}x one exact p_f; finite differences of the exact tail on common "
        f"angles {t_exfd:.2f} s = {t_exfd / t_exs:.1f}x the sensitivities"
    )


def bench_task(repeats, n_poses=200, n=100_000):
    mech = load_mechanism("ur5", e_max=3e-3)
    q0 = np.array(POSES["ur5"][0])
    qs = q0 + np.linspace(0.0, 1.0, n_poses)[:, None] * 0.5
    t_task = best_of(repeats, lambda: task_reliability(mech, qs, n_samples=n, seed=0))
    states = [mech.limit_state_at(mech.pose(q).q) for q in qs[:10]]
    t_one = best_of(1, lambda: [monte_carlo(ls, n_samples=n, seed=0) for ls in states]) / 10
    print(
        f"task ur5, {n_poses} poses x {n} samples: {t_task:.2f} s (target < 2 s); "
        f"{n_poses} separate MC runs ~ {t_one * n_poses:.1f} s = {t_one * n_poses / t_task:.1f}x"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--samples", type=int, default=100_000)
    ap.add_argument("--exact-samples", type=int, default=4096)
    args = ap.parse_args()
    for name in POSES:
        bench_sensitivity(name, args.repeats, args.samples, args.exact_samples)
    bench_task(args.repeats)


if __name__ == "__main__":
    main()
