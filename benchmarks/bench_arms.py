"""Fast on the arms people have (issue 14): fixed costs, GRI on few poses, the exact method on 3-7 angles.

Everything is a ratio against a baseline measured in the same run (the machine may be
shared; ratios move far less than times):

1. Fixed costs, median of ``--repeats`` fresh interpreters: ``import pinclear`` and
   ``pinclear pf paper_3r --q=0.3,-1,-1.2`` against ``python -c "import numpy,
   pinocchio"`` (the floor). Targets: import <= 0.3 s, pf <= 0.5 s wall.
2. GRI over 10 poses x 1e5 samples (3R, batched MC) against drawing the 1e5 x 15 standard
   normals it needs (bare numpy). Target <= 50 ms.
3. The exact method to 1% relative standard error at p_f ~ 1e-3 and ~ 1e-6 on the
   paper's 3R, UR5 (6 angles) and Panda (7 angles, ``panda_hand_tcp``), median over
   ``--seeds`` seeds, CPU time (process time: robust to other load) and wall time.
   Targets: UR5 <= 2x the 3R, Panda <= 3x the 3R (ratios of the same level).
4. GRI over 1000 Panda poses (a 10 x 10 x 10 box in front of it, e_max 3 mm: p_f 1e-3 to
   0.2) with the exact method (batched, shared angle points, 5% per pose), against batched
   MC (1e5 samples) in the same run: CPU ms per pose (target <= 5) and the agreement
   (z of the GRI, spread of the per-pose z where MC counts >= 20 failures).

The timed kernels run on one core: BLAS is pinned to one thread before numpy loads
(under load a multi-threaded OpenBLAS turns a 2 ms product into 20 ms).

    PYTHONPATH=. python benchmarks/bench_arms.py [--repeats 5] [--seeds 7]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import replace  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

#: (robot, frame, q, {level: e_max}) with e_max tuned so that p_f is near the level.
ARMS = {
    "3R": ("paper_3r", "ee", [0.3, -1.0, -1.2], {1e-3: 1.3838e-3, 1e-6: 1.7884e-3}),
    "UR5": ("ur5", "tool0", [0.3, -1.2, 1.5, -0.8, 1.2, 0.4], {1e-3: 4.6356e-3, 1e-6: 5.7041e-3}),
    "Panda": (
        "panda",
        "panda_hand_tcp",
        [0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8],
        {1e-3: 3.9553e-3, 1e-6: 5.2066e-3},
    ),
}


def _wall(cmd: list[str], repeats: int) -> float:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        subprocess.run(cmd, check=True, env=env, stdout=subprocess.DEVNULL)
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def fixed_costs(repeats: int) -> None:
    py = sys.executable
    floor = _wall([py, "-c", "import numpy, pinocchio"], repeats)
    imp = _wall([py, "-c", "import pinclear"], repeats)
    imp_all = _wall([py, "-c", "import pinclear; pinclear.load_robot; pinclear.estimate"], repeats)
    pf = _wall([py, "-m", "pinclear", "pf", "paper_3r", "--q=0.3,-1,-1.2"], repeats)
    print(f"1. fixed costs (median of {repeats} fresh interpreters, wall)")
    for label, t, target in [
        ("floor: python -c 'import numpy, pinocchio'", floor, ""),
        ("import pinclear", imp, "; target <= 0.3 s"),
        ("import pinclear + first use of load_robot", imp_all, ""),
        ("pinclear pf paper_3r --q=0.3,-1,-1.2", pf, "; target <= 0.5 s"),
    ]:
        print(f"   {label:46} {t:6.3f} s  ({t / floor:4.2f}x floor{target})")


def _best(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def gri_few_poses(repeats: int) -> None:
    from pinclear.mechanisms.robots import load_robot
    from pinclear.mechanisms.serial import clearance_limit_state
    from pinclear.reliability import batch
    from pinclear.workspace.indices import gri

    robot = load_robot("paper_3r")
    rng = np.random.default_rng(0)
    qs = [np.array([0.3, -1.0, -1.2]) + 0.1 * rng.standard_normal(3) for _ in range(10)]
    states = [clearance_limit_state(robot.model, robot.data, q, "ee") for q in qs]
    gen = np.random.default_rng(1)
    bare = _best(lambda: gen.standard_normal((100_000, 15)), repeats)

    def run():
        batch._FEATURE_CACHE.clear()  # cold: no cached samples
        gri(states, np.ones(10), n_samples=100_000, seed=0)

    run()
    t = _best(run, repeats)
    print("2. GRI over 10 poses x 1e5 samples (3R, batched MC, cold; best of repeats)")
    print(f"   {'bare: 1e5 x 15 standard normals':46} {bare * 1e3:6.1f} ms")
    print(
        f"   {'gri(10 poses, n_samples=1e5)':46} {t * 1e3:6.1f} ms  ({t / bare:4.1f}x bare; target <= 50 ms)"
    )


def exact_arms(seeds: int) -> None:
    from pinclear.mechanisms.robots import load_robot
    from pinclear.mechanisms.serial import clearance_limit_state
    from pinclear.reliability.exact import conditional_exact

    rows = {}
    for arm, (name, frame, q, levels) in ARMS.items():
        robot = load_robot(name)
        ls0 = clearance_limit_state(robot.model, robot.data, np.array(q), frame)
        conditional_exact(replace(ls0, e_max=levels[1e-3]), target_cov=0.05, seed=99)  # warm-up
        for level, e_max in levels.items():
            ls = replace(ls0, e_max=e_max)
            cpu, wall, res = [], [], []
            for s in range(seeds):
                c = time.process_time()
                r = conditional_exact(ls, target_cov=0.01, seed=s)
                cpu.append(time.process_time() - c)
                wall.append(r.seconds)
                res.append(r)
            rows[arm, level] = (statistics.median(cpu), statistics.median(wall), res)
    print(f"3. exact method to 1% relative standard error (median of {seeds} seeds)")
    cols = ("arm", "level", "p_f", "CoV", "angles", "strata", "cpu ms", "wall ms", "cpu/3R", "wall/3R")
    print("   " + " ".join(f"{c:>8}" for c in cols) + "  target")
    for (arm, level), (cpu, wall, res) in rows.items():
        base_cpu, base_wall, _ = rows["3R", level]
        r = res[0]
        d = r.diagnostics.details
        strata = len(d["component_weights"]) if d["proposal"] == "mixture" else 1
        target = {"3R": "", "UR5": "<= 2x", "Panda": "<= 3x"}[arm]
        trusted = all(x.diagnostics.trusted for x in res)
        print(
            f"   {arm:>8} {level:8.0e} {statistics.median(x.p_f for x in res):8.3g} {r.cov:8.4f} "
            f"{int(statistics.median(x.n_samples for x in res)):8d} {strata:8d} "
            f"{cpu * 1e3:8.1f} {wall * 1e3:8.1f} {cpu / base_cpu:8.2f} {wall / base_wall:8.2f}  {target}"
            + ("" if trusted else "  (a run not trusted)")
        )


def gri_panda_exact(n_axis: int) -> None:
    import pinclear
    from pinclear.reliability.batch import batch_failure_counts
    from pinclear.reliability.exact.batch import batch_conditional_exact
    from pinclear.workspace import Box
    from pinclear.workspace.indices import EXACT_BATCH_TARGET_COV, _solved_quadrature

    mech = pinclear.load_mechanism("panda", e_max=3e-3)
    box = Box(lower=(0.35, -0.15, 0.35), upper=(0.55, 0.15, 0.6), n=(n_axis,) * 3)
    quad, _ = _solved_quadrature(mech, box, "error", None)
    states = [mech.limit_state_at(q) for q in quad.configurations]
    w = quad.weights / quad.weights.sum()
    c = time.process_time()
    mc = batch_failure_counts(states, n_samples=100_000, seed=0)
    t_mc = time.process_time() - c
    c = time.process_time()
    ex = batch_conditional_exact(states, target_cov=EXACT_BATCH_TARGET_COV, seed=0)
    t_ex = time.process_time() - c
    g_mc, se_mc = mc.weighted_mean(w)
    g_ex, se_ex = ex.weighted_mean(w)
    ok = mc.failures >= 20
    z = (ex.p_f - mc.p_f)[ok] / np.hypot(ex.std_error, mc.std_error)[ok]
    P = len(states)
    print(f"4. GRI over {P} Panda poses (box, e_max 3 mm; CPU time, one run)")
    print(
        f"   p_f range {ex.p_f.min():.2g} .. {ex.p_f.max():.2g}; "
        f"fallbacks to the per-pose mixture: {ex.fallback.size}"
    )
    print(f"   {'batched MC, 1e5 samples':46} {t_mc / P * 1e3:6.2f} ms/pose  GRI {g_mc:.5f} +- {se_mc:.5f}")
    print(
        f"   {'batched exact, 5% per pose':46} {t_ex / P * 1e3:6.2f} ms/pose  GRI {g_ex:.5f} +- {se_ex:.5f}"
        f"  ({t_ex / t_mc:4.2f}x MC; target <= 5 ms/pose)"
    )
    print(
        f"   agreement: GRI z {(g_ex - g_mc) / np.hypot(se_ex, se_mc):+.2f}; per pose ({ok.sum()} resolved): "
        f"sd(z) {z.std():.2f}, max |z| {np.abs(z).max():.2f}"
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seeds", type=int, default=7)
    ap.add_argument("--box", type=int, default=10, help="points per axis of the Panda GRI box")
    args = ap.parse_args(argv)
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"load average {os.getloadavg()[0]:.1f}; python {platform.python_version()}"
    )
    fixed_costs(args.repeats)
    gri_few_poses(args.repeats)
    exact_arms(args.seeds)
    gri_panda_exact(args.box)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
