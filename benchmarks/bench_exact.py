"""Time to a 1% relative standard error: exact conditional method vs plain Monte Carlo.

At the paper's 3R pose q = (0.3, -1.0, -1.2) (frame "ee"), e_max is tuned so that
p_f is near 1e-1, 1e-3, 1e-6 and 1e-9. For each level the exact method
(:func:`pinclear.reliability.exact.conditional_exact`, target_cov=0.01) is timed
(median of five seeds), and plain Monte Carlo's time to the same relative error is
measured where it is feasible (p_f >= 5e-4 by default) and otherwise extrapolated
from its measured per-sample cost and the binomial sample count
``(1 - p) / (p * 0.01^2)``. The exact method's cost is split into exact tails and
saddle-point tails (the control variate, pilots and mode search); the same run is
repeated with ``control_variate=False`` as the baseline of the control variate.
Run::

    PYTHONPATH=. python benchmarks/bench_exact.py [--quick] [--mc-limit 1e-3]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from dataclasses import replace

import numpy as np

from pinclear.mechanisms.robots import load_robot
from pinclear.mechanisms.serial import clearance_limit_state
from pinclear.reliability.exact import conditional_exact
from pinclear.reliability.mc import monte_carlo

LEVELS = (1e-1, 1e-3, 1e-6, 1e-9)
TARGET = 0.01


def tune_e_max(ls, level: float, e0: float) -> float:
    """Secant iteration on log p_f(e_max) with a cheap (5%) exact estimate."""
    e_a, e_b = e0, e0 * 1.1
    la = math.log(conditional_exact(replace(ls, e_max=e_a), target_cov=0.05, seed=99).p_f)
    lb = math.log(conditional_exact(replace(ls, e_max=e_b), target_cov=0.05, seed=99).p_f)
    target = math.log(level)
    for _ in range(8):
        if abs(lb - target) < 0.05 or lb == la:
            break
        e_new = e_b + (target - lb) * (e_b - e_a) / (lb - la)
        e_new = min(max(e_new, 0.5 * e_b), 2.0 * e_b)
        e_a, la = e_b, lb
        e_b = e_new
        lb = math.log(conditional_exact(replace(ls, e_max=e_b), target_cov=0.05, seed=99).p_f)
    return e_b


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="one repetition, MC only at 1e-1")
    parser.add_argument(
        "--mc-limit", type=float, default=5e-4, help="measure MC directly for p_f >= this (else extrapolate)"
    )
    args = parser.parse_args(argv)
    reps = 1 if args.quick else 5
    mc_limit = 1e-1 if args.quick else args.mc_limit

    robot = load_robot("paper_3r")
    ls0 = clearance_limit_state(robot.model, robot.model.createData(), np.array([0.3, -1.0, -1.2]), "ee")
    conditional_exact(ls0, target_cov=0.05)  # warm-up (imports, caches)

    # per-sample cost of plain MC, measured once on 1e6 samples
    t = time.perf_counter()
    monte_carlo(ls0, n_samples=1_000_000, seed=0)
    mc_per_sample = (time.perf_counter() - t) / 1_000_000

    rows = []
    e_guess = 0.9e-3
    for level in LEVELS:
        e_max = tune_e_max(ls0, level, e_guess)
        e_guess = e_max
        ls = replace(ls0, e_max=e_max)
        runs = [conditional_exact(ls, target_cov=TARGET, seed=s) for s in range(reps)]
        t_exact = statistics.median(r.seconds for r in runs)
        plain = [conditional_exact(ls, target_cov=TARGET, seed=s, control_variate=False) for s in range(reps)]
        t_plain = statistics.median(r.seconds for r in plain)
        best = runs[0]
        p = best.p_f
        if p >= mc_limit:
            mc = monte_carlo(ls, target_cov=TARGET, max_samples=50_000_000, seed=1)
            t_mc, how, n_mc = mc.seconds, "measured", mc.n_samples
        else:
            n_mc = int(math.ceil((1.0 - p) / (p * TARGET**2)))
            t_mc, how = n_mc * mc_per_sample, "extrapolated"
        d = best.diagnostics.details
        rows.append(
            (
                level,
                e_max,
                p,
                best.cov,
                best.n_samples,
                d["n_exact_tails"],
                d["n_spa_tails"],
                d["proposal"],
                t_exact,
                t_plain,
                n_mc,
                t_mc,
                how,
            )
        )

    print(
        f"paper 3R, q = (0.3, -1.0, -1.2), target relative standard error {TARGET:.0%}; "
        f"MC cost {mc_per_sample * 1e6:.2f} us/sample (measured)"
    )
    head = (
        f"{'level':>7} {'e_max [m]':>10} {'p_f':>10} {'cov':>6} {'angles':>7} {'exact':>6} "
        f"{'SPA':>6} {'proposal':>8} {'exact [s]':>9} {'no CV [s]':>9} {'MC samples':>11} "
        f"{'MC [s]':>10} {'MC/exact':>9}  MC time"
    )
    print(head)
    print("-" * len(head))
    for level, e_max, p, cov, n_ang, n_ex, n_spa, prop, t_ex, t_plain, n_mc, t_mc, how in rows:
        print(
            f"{level:7.0e} {e_max:10.4e} {p:10.3e} {cov:6.4f} {n_ang:7d} {n_ex:6d} "
            f"{n_spa:6d} {prop:>8} {t_ex:9.3f} {t_plain:9.3f} {n_mc:11.3e} {t_mc:10.3g} "
            f"{t_mc / t_ex:9.3g}  {how}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
