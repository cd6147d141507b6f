"""Monte Carlo speed: pinclear's vectorised p_f against two baselines in the same run.

* naive: one Pinocchio forward-kinematics walk with the screws inserted per sample
  (what a per-sample loop over ``pin`` costs);
* bare: just drawing the random numbers a sample needs (5 standard normals and one
  cosine/sine pair per joint) with numpy, the floor any Monte Carlo pays.

Targets (issue 2): >= 100x faster than naive; 1e5 samples at one 3R pose within 2x of
bare. Prints microseconds per sample and the ratios. Timings are the best of a few
repeats, since the machine is shared and noisy.

    python benchmarks/bench_mc.py [--samples 100000] [--repeats 5]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from pinclear import ClearanceSpec, clearance_joints, clearance_limit_state, exact_error, load_robot
from pinclear.reliability.mc import monte_carlo


def best_of(repeats, fn):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def bench(name, frame, q, n, repeats, naive_n):
    robot = load_robot(name)
    model, data = robot.model, robot.data
    ls = clearance_limit_state(model, data, q, frame)
    nj = ls.clearances.n_joints
    joints = clearance_joints(model, frame)
    res = ls.clearances

    def ours():
        monte_carlo(ls, n_samples=n, seed=1)

    def bare():
        rng = np.random.default_rng(1)
        z = rng.standard_normal((n, 5 * nj))
        g = z[:, 2::5]
        np.cos(g)
        np.sin(g)

    def naive():
        rng = np.random.default_rng(1)
        fails = 0
        for _ in range(naive_n):
            de = res.screws(rng.standard_normal(res.dim))
            err = exact_error(model, data, q, frame, de, joints=joints)
            fails += np.linalg.norm(err[3:]) > 1e-3
        return fails

    ours()  # warm-up
    t_ours = best_of(repeats, ours) / n
    t_bare = best_of(repeats, bare) / n
    t_naive = best_of(max(1, repeats // 2), naive) / naive_n
    p = monte_carlo(ls, n_samples=n, seed=1).p_f
    print(f"{name:9s} joints={nj}  p_f={p:.4g}")
    print(f"  pinclear MC     {1e6 * t_ours:9.3f} us/sample   ({n} samples: {n * t_ours:.4f} s)")
    print(f"  bare draws      {1e6 * t_bare:9.3f} us/sample")
    print(f"  naive pin loop  {1e6 * t_naive:9.3f} us/sample")
    print(f"  speed-up vs naive: {t_naive / t_ours:8.1f}x   (target >= 100x)")
    print(f"  cost vs bare:      {t_ours / t_bare:8.2f}x   (target <= 2x for the 3R)")
    return t_naive / t_ours, t_ours / t_bare


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=100_000)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--naive-samples", type=int, default=3000)
    args = ap.parse_args(argv)
    print(f"clearance defaults: {ClearanceSpec().default}")
    bench("paper_3r", "ee", [0.3, -1.0, -1.2], args.samples, args.repeats, args.naive_samples)
    bench("ur5", "tool0", [0.0, -1.2, 1.4, -0.6, 1.3, 0.2], args.samples, args.repeats, args.naive_samples)


if __name__ == "__main__":
    main()
