"""Nonlinear p_f at 1% relative error (mc-cv) against the linear exact method at 1%.

Three 5R poses (the reference, the point (0.03, 0.12) m and the pose near its type II
singularity) and one UR5 pose, e_max chosen so that p_f >= 1e-3. Goal: the nonlinear
estimate within 5x the linear exact method's time. Timings are ratios measured in the
same run (the machine may be loaded by other work: read the ratios, not the seconds).

    PYTHONPATH=$PWD python benchmarks/bench_nonlinear.py
"""

from __future__ import annotations

import time

from pinclear.mechanisms import load_mechanism
from pinclear.mechanisms.nonlinear import nonlinear_limit_state
from pinclear.reliability import estimate
from pinclear.reliability.control_variate import control_variate_pf

CASES = [
    ("paper_5r", None, 6.0e-4),
    ("paper_5r", {"point": [0.03, 0.12]}, 1.2e-3),
    ("paper_5r", [1.4065, 1.7351], 1.5e-3),
    ("ur5", [0.4, -1.1, 1.3, -0.7, 1.2, 0.3], 4.0e-3),
]


def main() -> None:
    print(f"{'case':34} {'p_lin':>10} {'p_nl':>10} {'cov_nl':>7} {'t_lin':>7} {'t_nl':>7} {'ratio':>6}")
    for name, q, e_max in CASES:
        mech = load_mechanism(name, e_max=e_max)
        nl = nonlinear_limit_state(mech, mech.pose(q).q)
        t = time.perf_counter()
        lin = estimate(nl.linear, "exact", target_cov=0.01, seed=0)
        t_lin = time.perf_counter() - t
        t = time.perf_counter()
        res = control_variate_pf(nl, target_cov=0.01, seed=0)
        t_nl = time.perf_counter() - t
        label = f"{name} q={q} e_max={e_max:g}"
        print(
            f"{label:34} {lin.p_f:10.4g} {res.p_f:10.4g} {res.cov:7.3f} {t_lin:7.2f} {t_nl:7.2f} "
            f"{t_nl / t_lin:6.1f}"
        )


if __name__ == "__main__":
    main()
