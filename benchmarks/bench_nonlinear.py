"""Nonlinear p_f at 1% relative error (mc-cv) against the linear exact method at 1%.

Three 5R poses (the reference, the point (0.03, 0.12) m and the pose near its type II
singularity) and one UR5 pose, e_max chosen so that p_f >= 1e-3. Goal: the nonlinear
estimate within 5x the linear exact method's time. Timings are ratios measured in the
same run, in process CPU time (``time.process_time``: all threads of this process, not
the time it waits for a core another job holds; the machine may be loaded by other
work: read the ratios, not the seconds);
both methods run once on the first case before anything is timed (the first call of a
LAPACK routine or a thread pool costs tens of ms in a fresh process). Columns: the
control ``mc-cv`` chose (``control="auto"``), its exact evaluations (pilot, Hessian
differences and band) and paired samples. ``--repeat N`` times each method N times,
interleaved, and keeps the fastest (the least disturbed by other work). BLAS runs on
one thread unless ``OPENBLAS_NUM_THREADS`` is set (both methods alike).

    PYTHONPATH=$PWD python benchmarks/bench_nonlinear.py [--control auto|linear|quadratic] [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import time

# one BLAS thread (unless set): on this 2-core machine shared with other jobs a threaded
# 10x32 matrix product costs 15x the CPU of a single-threaded one (the threads spin)
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from pinclear.mechanisms import load_mechanism
from pinclear.mechanisms.nonlinear import nonlinear_limit_state
from pinclear.reliability import estimate
from pinclear.reliability.control_variate import CONTROLS, control_variate_pf

CASES = [
    ("paper_5r", None, 6.0e-4),
    ("paper_5r", {"point": [0.03, 0.12]}, 1.2e-3),
    ("paper_5r", [1.4065, 1.7351], 1.5e-3),
    ("ur5", [0.4, -1.1, 1.3, -0.7, 1.2, 0.3], 4.0e-3),
]


def _warm_up(control: str) -> None:
    name, q, e_max = CASES[2]
    mech = load_mechanism(name, e_max=e_max)
    nl = nonlinear_limit_state(mech, mech.pose(q).q)
    estimate(nl.linear, "exact", target_cov=0.1, seed=1)
    control_variate_pf(nl, target_cov=0.2, seed=1, control=control)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--control", default="auto", choices=CONTROLS)
    parser.add_argument("--repeat", type=int, default=1)
    args = parser.parse_args()
    control = args.control
    _warm_up(control)
    head = f"{'case':34} {'p_lin':>9} {'p_nl':>9} {'cov_nl':>6} {'control':>9} {'exact':>6} {'pairs':>8}"
    print(f"{head} {'t_lin':>6} {'t_nl':>6} {'ratio':>6}")
    for name, q, e_max in CASES:
        mech = load_mechanism(name, e_max=e_max)
        nl = nonlinear_limit_state(mech, mech.pose(q).q)
        t_lin = t_nl = float("inf")
        for _ in range(max(1, args.repeat)):
            t = time.process_time()
            lin = estimate(nl.linear, "exact", target_cov=0.01, seed=0)
            t_lin = min(t_lin, time.process_time() - t)
            t = time.process_time()
            res = control_variate_pf(nl, target_cov=0.01, seed=0, control=control)
            t_nl = min(t_nl, time.process_time() - t)
        x = res.extras
        label = f"{name} {q if q is not None else 'reference'} {e_max:g}"
        print(
            f"{label:34} {lin.p_f:9.4g} {res.p_f:9.4g} {res.cov:6.3f} {x['control']:>9} "
            f"{x['exact_evaluations']:6d} {x['paired_samples']:8d} "
            f"{t_lin:6.2f} {t_nl:6.2f} {t_nl / t_lin:6.1f}"
        )


if __name__ == "__main__":
    main()
