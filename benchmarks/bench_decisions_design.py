"""Benchmarks of tolerance allocation and design optimisation, each with a same-run baseline.

    PYTHONPATH=. python benchmarks/bench_decisions_design.py

- allocation, UR5 at ten poses (goal < 60 s); baseline: one exact-method p_f per pose
  at 5% relative error (what the verification alone costs);
- 3R optimisation (goal < 60 s); baseline: the brute-force sweep of 15 designs.
Timings depend on the machine's load: read the ratios.
"""

from __future__ import annotations

import time

import numpy as np

from pinclear.decisions import allocate, optimize
from pinclear.mechanisms import load_mechanism
from pinclear.reliability import estimate


def bench_allocation() -> None:
    mech = load_mechanism("ur5")
    rng = np.random.default_rng(0)
    qs = np.array([0.0, -1.2, 1.5, -1.9, -1.57, 0.0]) + rng.uniform(-0.6, 0.6, (10, 6))
    t = time.perf_counter()
    for q in qs:
        estimate(mech.limit_state_at(q), "exact", target_cov=0.05, seed=1)
    base = time.perf_counter() - t
    t = time.perf_counter()
    res = allocate(mech, qs, target_pf=1e-3, n_samples=1024)
    took = time.perf_counter() - t
    print(
        f"allocation UR5 x10 poses: {took:.1f} s (goal < 60 s), {res.n_evaluations} evaluations, "
        f"cost {res.cost:.3g} vs uniform {res.uniform.cost:.3g}; baseline 10 exact p_f {base:.2f} s "
        f"-> ratio {took / base:.1f}"
    )


def bench_optimize() -> None:
    study = {
        "seed": 0,
        "samples": 256,
        "verify_samples": 256,
        "design": {"family": "paper_3r", "variables": {"t": {"bounds": [0.03, 0.33]}}},
    }
    t = time.perf_counter()
    res = optimize(study, sweep_values=15)
    total = time.perf_counter() - t
    sweep = res.sweep["seconds"]
    print(
        f"3R optimisation: {total - sweep:.1f} s without the sweep (goal < 60 s), "
        f"{res.n_evaluations} evaluations, t* = {res.variables['t']:.4f}; baseline sweep of 15 designs "
        f"{sweep:.1f} s (best t = {res.sweep['best']['t']:.3f}) -> ratio {(total - sweep) / sweep:.2f}"
    )


if __name__ == "__main__":
    bench_allocation()
    bench_optimize()
