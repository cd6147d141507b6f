"""GRI of the paper's 3R over >= 1000 poses at 1e5 samples each, against baselines.

Prints, measured in this run:

* the batched float32 kernel (pinclear.reliability.batch) on 1000 poses x 1e5 samples (cold and
  with the sample features cached), and the float64 kernel on the same samples,
  with the number of failure counts that differ between float32 and float64;
* the lead's ``monte_carlo_batch`` (float64, common random numbers);
* a per-pose loop of ``pinclear.reliability.mc.monte_carlo`` (the foundation), on
  all poses (``--loop-poses`` to time a subset and extrapolate);
* GRI with ``method="exact"`` when that method is available;
* the full Fig. 8 sweep (35 designs).

Run: ``PYTHONPATH=. python benchmarks/bench_gri.py [--loop-poses 100]``
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import pinocchio as pin

from pinclear.design import sweep
from pinclear.mechanisms.serial import SerialMechanism
from pinclear.paper import paper_3r_torus
from pinclear.paper.family import paper_3r_family
from pinclear.paper.models import paper_3r_urdf
from pinclear.reliability import ReliabilityError, get_method
from pinclear.reliability.batch import batch_failure_counts
from pinclear.reliability.mc import monte_carlo, monte_carlo_batch
from pinclear.workspace.indices import gri


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=100_000)
    ap.add_argument(
        "--loop-poses",
        type=int,
        default=None,
        help="time the per-pose loop on this many poses and extrapolate",
    )
    ap.add_argument(
        "--e-max", type=float, default=5e-4, help="threshold [m] (5e-4 gives p_f of order 0.1 over the torus)"
    )
    a = ap.parse_args()
    model = pin.buildModelFromXML(paper_3r_urdf())
    mech = SerialMechanism(model, "ee", e_max=a.e_max)
    quad = paper_3r_torus(0.15, 0.10, n=(5, 10, 20)).quadrature()
    t = time.perf_counter()
    qs = mech.configurations(quad.points).configurations
    states = mech.limit_states(qs)
    print(f"{len(states)} poses (torus part), IK + error maps {time.perf_counter() - t:.2f} s")
    n = a.samples
    work = len(states) * n
    t = time.perf_counter()
    b32 = batch_failure_counts(states, n_samples=n, seed=0)
    cold = time.perf_counter() - t
    t = time.perf_counter()
    b32 = batch_failure_counts(states, n_samples=n, seed=0)
    warm = time.perf_counter() - t
    t = time.perf_counter()
    b64 = batch_failure_counts(states, n_samples=n, seed=0, dtype=np.float64)
    t64 = time.perf_counter() - t
    diff = np.abs(b32.failures - b64.failures)
    print(
        f"batched float32: {cold:.3f} s cold, {warm:.3f} s with cached features "
        f"({work / cold / 1e6:.0f} M sample-poses/s)"
    )
    print(
        f"batched float64: {t64:.3f} s; float32 vs float64 on the same samples: "
        f"{int(diff.sum())} of {int(b64.failures.sum())} failures differ "
        f"(max {int(diff.max())} at one pose of {n} samples)"
    )
    t = time.perf_counter()
    monte_carlo_batch(states, n_samples=n, seed=0)
    lead = time.perf_counter() - t
    k = len(states) if a.loop_poses is None else min(a.loop_poses, len(states))
    t = time.perf_counter()
    loop = [monte_carlo(s, n_samples=n, seed=0).extras["failures"] for s in states[:k]]
    per_pose = (time.perf_counter() - t) * len(states) / k
    assert np.array_equal(loop, b64.failures[:k]), "float64 batch must equal the per-pose loop"
    print(f"monte_carlo_batch (lead, float64): {lead:.3f} s")
    print(
        f"per-pose monte_carlo loop: {per_pose:.2f} s"
        + (f" (extrapolated from {k} poses)" if k < len(states) else "")
    )
    print(
        f"speed-up of batched float32 over the per-pose loop: {per_pose / cold:.1f}x cold, "
        f"{per_pose / warm:.1f}x warm; over monte_carlo_batch: {lead / cold:.1f}x"
    )
    res = gri(states, quad.weights, weights_low=quad.weights_low, n_samples=n, seed=0)
    print(
        f"GRI = {res.gri:.5g} +- {res.std_error:.2g} (sampling {res.sampling_std_error:.2g}, "
        f"quadrature {res.quadrature_error:.2g})"
    )
    try:
        get_method("exact")
    except ReliabilityError as exc:
        print(f"exact method: not available ({exc})")
    else:
        t = time.perf_counter()
        ex = gri(states, quad.weights, weights_low=quad.weights_low, method="exact", seed=0)
        print(
            f"GRI exact = {ex.gri:.5g} +- {ex.std_error}: {time.perf_counter() - t:.2f} s "
            f"for {len(states)} poses"
        )
    ts = np.linspace(0.01, 0.345, 35)
    t = time.perf_counter()
    sweep("t", ts, paper_3r_family(region_n=(3, 8, 16)), n_samples=n, seed=0)
    print(f"Fig. 8 sweep, {ts.size} designs x 384 poses x {n} samples: {time.perf_counter() - t:.1f} s")


if __name__ == "__main__":
    main()
