"""Wall time of each method to reach 1% relative standard error on three 3R poses.

Poses with p_f near 1e-1, 1e-3 and 1e-6 (theta_2, theta_3 in deg). A high-accuracy
reference is computed in the same run (importance sampling at 0.2% CoV, or the exact
method at 0.1% when installed). Plain Monte Carlo's time to 1% is measured on a
bounded run and extrapolated by 1/(p cov^2) samples when it would exceed the budget
(marked "extrapolated"). FORM and SORM report their final answer. The exact method runs
with ``--seeds`` seeds and IS with 3: the run of median time is reported, with the worst
error of all runs. The target ratio is "exact at least 100x faster than MC at
p_f = 1e-3 for the same error".

Usage: python benchmarks/bench_methods.py [--mc-budget SAMPLES] [--seeds N]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from pinclear.errors import ReliabilityError
from pinclear.mechanisms.robots import load_robot
from pinclear.mechanisms.serial import clearance_limit_state
from pinclear.reliability import estimate

POSES = {"1e-1": (-45.0, -90.0), "1e-3": (-90.0, 0.0), "1e-6": (-90.0, 35.0)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mc-budget", type=int, default=4_000_000)
    parser.add_argument(
        "--seeds",
        type=int,
        default=21,
        help="runs (seeds) of the exact method per pose; the median time is reported",
    )
    args = parser.parse_args(argv)
    if args.seeds < 1 or args.mc_budget < 1000:
        parser.error(f"need --seeds >= 1 and --mc-budget >= 1000; got {args.seeds}, {args.mc_budget}")
    robot = load_robot("paper_3r")
    model, data = robot.model, robot.model.createData()
    print("pose | method | p_f | rel.err vs ref | CoV | seconds | evaluations | trusted")
    for label, (t2, t3) in POSES.items():
        ls = clearance_limit_state(model, data, np.radians([0.0, t2, t3]), "ee")
        try:
            ref = estimate(ls, "exact", target_cov=0.001, seed=99)
        except ReliabilityError:
            ref = estimate(ls, "is", target_cov=0.002, seed=99, max_samples=20_000_000)
        print(
            f"{label} | reference ({ref.method}) | {ref.p_f:.4g} | - | {ref.cov:.2g} | "
            f"{ref.seconds:.2f} | {ref.n_evaluations} | {ref.diagnostics.trusted}"
        )
        runs = {}
        need = int(np.ceil(1.0 / (ref.p_f * 1e-4)))  # MC samples for 1% CoV
        t = time.perf_counter()
        mc = estimate(ls, "mc", n_samples=min(need, args.mc_budget), seed=1)
        mc_time = (time.perf_counter() - t) * need / mc.n_samples
        note = "" if need <= args.mc_budget else " (extrapolated)"
        runs["mc"] = (mc, mc_time, note)
        for name, opts, n_seeds in [
            ("form", {}, 1),
            ("sorm", {"formula": "breitung"}, 1),
            ("is", {"target_cov": 0.01}, 3),
            ("exact", {"target_cov": 0.01}, args.seeds),
        ]:
            try:
                results = [estimate(ls, name, seed=2 + k, **opts) for k in range(n_seeds)]
            except ReliabilityError as exc:
                print(f"{label} | {name} | n/a ({exc})")
                continue
            # the run of median time (machines here are noisy); the worst error of all
            res = sorted(results, key=lambda r: r.seconds)[n_seeds // 2]
            worst = max(results, key=lambda r: abs(r.p_f - ref.p_f))
            err_w = abs(worst.p_f - ref.p_f) / ref.p_f
            z_w = "" if not worst.std_error else f" = {abs(worst.p_f - ref.p_f) / worst.std_error:.1f} SE"
            note = "" if n_seeds == 1 else f" (median of {n_seeds} seeds; worst error {err_w:.3f}{z_w})"
            runs[name] = (res, res.seconds, note)
        for name, (res, secs, note) in runs.items():
            err = abs(res.p_f - ref.p_f) / ref.p_f
            cov = "-" if res.cov is None else f"{res.cov:.2g}"
            print(
                f"{label} | {name} | {res.p_f:.4g} | {err:.3f} | {cov} | {secs:.3f}{note} | "
                f"{res.n_evaluations} | {res.diagnostics.trusted}"
            )
        if "exact" in runs:
            print(f"{label} | speed-up exact vs MC at 1% | {runs['mc'][1] / runs['exact'][1]:.0f}x")
        print(f"{label} | speed-up IS vs MC at 1% | {runs['mc'][1] / runs['is'][1]:.1f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
