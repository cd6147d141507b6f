"""FORM with every design point, and importance sampling, against a baseline and OpenTURNS.

Issue 14's targets, each measured beside its baselines in the same run (ratios first; the
machine may be shared, so times are best-of-``--repeats``):

1. FORM (``variant="multi"``, default options, seed 0) at the three poses of
   ``bench_methods.py`` and the 3R's easy pose, and at one UR5 pose: limit-state
   evaluations of the design-point search (target <= 2000) and wall time per pose
   (target <= 150 ms), the design points found (betas; each matched to the baseline's
   by location), the total evaluations including the subset-simulation probe that
   decides ``trusted``, and OpenTURNS' FORM (Abdo-Rackwitz from the origin, the same
   exact gradients).
2. ``is`` at the easy poses (3R p_f ~ 0.06, UR5 ~ 2.6e-3): work = time x CoV^2 against
   OpenTURNS' FORM-based importance sampling (``PostAnalyticalImportanceSampling``) and
   its standard-space cross-entropy importance sampling, each given the same CoV
   target; the reference is the exact method at 0.2% CoV.

The baseline is the code of ``--baseline-ref`` (default: the commit this work branched
from), exported with ``git archive`` into a temporary directory and run in a fresh
interpreter, as is the working tree; BLAS is pinned to one thread in both.

    PYTHONPATH=. python benchmarks/bench_form.py [--baseline-ref REF] [--repeats 3]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
#: The commit this work branched from (main before the faster search).
BASELINE_REF = "447435b"
#: label -> (robot, q, e_max or None for the robot's default).
POSES = {
    "3R 1e-1": ("paper_3r", [0.0, np.radians(-45.0), np.radians(-90.0)], None),
    "3R 1e-3": ("paper_3r", [0.0, np.radians(-90.0), 0.0], None),
    "3R 1e-6": ("paper_3r", [0.0, np.radians(-90.0), np.radians(35.0)], None),
    "3R easy": ("paper_3r", [0.3, -1.0, -1.2], None),
    "UR5": ("ur5", [0.3, -1.2, 1.5, -0.8, 1.2, 0.4], 4.45e-3),
}
IS_POSES = ("3R easy", "UR5")
IS_COV = 0.02


def _limit_state(label: str):
    from pinclear.mechanisms.load import load_mechanism

    name, q, e_max = POSES[label]
    mech = load_mechanism(name) if e_max is None else load_mechanism(name, e_max=e_max)
    return mech.limit_state_at(np.asarray(q, dtype=float))


def _best(fn, repeats: int):
    best, out = np.inf, None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def measure(repeats: int) -> dict:
    """FORM and IS numbers of the pinclear on ``sys.path`` (the worker's job)."""
    from pinclear.reliability import estimate

    out = {"form": {}, "is": {}}
    for label in POSES:
        ls = _limit_state(label)
        estimate(ls, "form", seed=0)  # warm caches
        secs, res = _best(lambda ls=ls: estimate(ls, "form", seed=0), repeats)
        d = res.diagnostics.details
        out["form"][label] = {
            "seconds": secs,
            "p_f": res.p_f,
            "trusted": res.diagnostics.trusted,
            "evaluations": res.n_evaluations,
            "probe_evaluations": d.get("probe_evaluations", 0),
            "betas": [p.beta for p in res.design_points],
            "points": [p.u.tolist() for p in res.design_points],
        }
    for label in IS_POSES:
        ls = _limit_state(label)
        runs = [estimate(ls, "is", target_cov=IS_COV, seed=s) for s in range(repeats)]
        out["is"][label] = [
            {"seconds": r.seconds, "p_f": r.p_f, "cov": r.cov, "trusted": r.diagnostics.trusted} for r in runs
        ]
    return out


def _worker(pythonpath: str, repeats: int) -> dict:
    env = dict(os.environ, PYTHONPATH=pythonpath)
    cmd = [sys.executable, __file__, "--emit", "--repeats", str(repeats)]
    done = subprocess.run(cmd, env=env, check=True, capture_output=True, text=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def _baseline_tree(ref: str, where: str) -> str:
    archive = subprocess.run(
        ["git", "-C", str(ROOT), "archive", ref, "pinclear"], check=True, capture_output=True
    ).stdout
    subprocess.run(["tar", "-x", "-C", where], input=archive, check=True)
    return where


def _ot_function(ls):
    import openturns as ot

    f = ot.PythonFunction(
        ls.dim,
        1,
        func_sample=lambda x: np.asarray(ls.value(np.asarray(x)))[:, None],
        gradient=lambda x: [[v] for v in ls.gradient(np.array(x))],
    )
    return f


def _ot_event(ls):
    import openturns as ot

    f = _ot_function(ls)
    vect = ot.RandomVector(ot.Normal(ls.dim))
    return f, ot.ThresholdEvent(ot.CompositeRandomVector(f, vect), ot.Less(), 0.0)


def _ot_form_algo(ot, event, dim: int):
    """OpenTURNS' FORM with Abdo-Rackwitz started at the origin (1.28 takes the start
    point on the optimizer only)."""
    solver = ot.AbdoRackwitz()
    solver.setStartingPoint(ot.Point(dim, 0.0))
    return ot.FORM(solver, event)


def ot_form(ls) -> dict:
    """OpenTURNS' FORM: Abdo-Rackwitz from the origin."""
    import openturns as ot

    f, event = _ot_event(ls)
    t = time.perf_counter()
    algo = _ot_form_algo(ot, event, ls.dim)
    try:
        algo.run()
        res = algo.getResult()
        beta, p = res.getHasoferReliabilityIndex(), res.getEventProbability()
    except Exception as exc:  # noqa: BLE001 (report any failure of the other library)
        return {"failed": str(exc).splitlines()[0][:60], "seconds": time.perf_counter() - t}
    return {
        "seconds": time.perf_counter() - t,
        "beta": beta,
        "p_f": p,
        "evaluations": f.getEvaluationCallsNumber() + f.getGradientCallsNumber(),
    }


def ot_is(ls, kind: str, seed: int) -> dict:
    """OpenTURNS' FORM-IS or cross-entropy IS to ``IS_COV`` (time includes its FORM)."""
    import openturns as ot

    ot.RandomGenerator.SetSeed(seed)
    f, event = _ot_event(ls)
    t = time.perf_counter()
    if kind == "form-is":
        form = _ot_form_algo(ot, event, ls.dim)
        form.run()
        algo = ot.PostAnalyticalImportanceSampling(form.getResult())
    else:
        algo = ot.StandardSpaceCrossEntropyImportanceSampling(event, 0.3)
        algo.setMaximumOuterSampling(1_000)
    if kind == "form-is":
        algo.setMaximumOuterSampling(10_000)
        algo.setBlockSize(1000)
        algo.setMaximumCoefficientOfVariation(IS_COV)
    else:
        algo.setMaximumOuterSampling(20_000)
    algo.run()
    res = algo.getResult()
    p = res.getProbabilityEstimate()
    cov = res.getCoefficientOfVariation()
    return {"seconds": time.perf_counter() - t, "p_f": p, "cov": cov}


def _match(base_pts, new_pts, rel: float = 1e-4) -> tuple[int, list[int], list[int]]:
    """Points of the two lists within ``rel * max(1, |u|)`` of each other."""
    a, b = np.array(base_pts), np.array(new_pts)
    used, missing = set(), []
    for i, u in enumerate(a):
        dist = np.linalg.norm(b - u, axis=1)
        j = int(np.argmin(dist))
        if dist[j] <= rel * max(1.0, float(np.linalg.norm(u))) and j not in used:
            used.add(j)
        else:
            missing.append(i)
    extra = [j for j in range(len(b)) if j not in used]
    return len(a) - len(missing), missing, extra


def report_form(base: dict, new: dict) -> None:
    print(
        "1. FORM, every design point (best of repeats; evaluations = limit-state values + "
        "gradients + Hessians)"
    )
    print(
        "   pose    | search evals base -> new (ratio) | ms base -> new (ratio) | total evals incl. probe "
        "| p_f base -> new | trusted | OpenTURNS FORM"
    )
    for label in POSES:
        b, n = base["form"][label], new["form"][label]
        sb, sn = b["evaluations"] - b["probe_evaluations"], n["evaluations"] - n["probe_evaluations"]
        ls = _limit_state(label)
        o = ot_form(ls)
        ot_txt = (
            f"failed ({o['failed']}) {o['seconds'] * 1e3:.0f} ms"
            if "failed" in o
            else f"beta {o['beta']:.4f} p_f {o['p_f']:.3g} {o['evaluations']} evals "
            f"{o['seconds'] * 1e3:.0f} ms"
        )
        print(
            f"   {label:8}| {sb:6d} -> {sn:5d} ({sb / sn:4.1f}x; <= 2000: {sn <= 2000}) "
            f"| {b['seconds'] * 1e3:5.0f} -> {n['seconds'] * 1e3:4.0f} ({b['seconds'] / n['seconds']:4.1f}x;"
            f" <= 150 ms: {n['seconds'] <= 0.15}) | {b['evaluations']} -> {n['evaluations']} "
            f"| {b['p_f']:.4g} -> {n['p_f']:.4g} | {b['trusted']} -> {n['trusted']} | {ot_txt}"
        )
    print("   design points (beta; '=' same location as the baseline's to 1e-4, '+' new, '-' lost)")
    for label in POSES:
        b, n = base["form"][label], new["form"][label]
        same, missing, extra = _match(b["points"], n["points"])
        kept = [f"={bb:.4f}" for i, bb in enumerate(b["betas"]) if i not in missing]
        lost = [f"-{b['betas'][i]:.4f}" for i in missing]
        new_ = [f"+{n['betas'][j]:.4f}" for j in extra]
        print(f"   {label:8}| {same}/{len(b['betas'])} same: " + " ".join(kept + lost + new_))


def report_is(base: dict, new: dict, repeats: int) -> None:
    from pinclear.reliability import estimate

    print(f"2. importance sampling to CoV {IS_COV}: work = seconds x CoV^2 (median of {repeats} seeds)")
    for label in IS_POSES:
        ls = _limit_state(label)
        ref = estimate(ls, "exact", target_cov=0.002, seed=99)
        rows = {"pinclear is (baseline)": base["is"][label], "pinclear is (new)": new["is"][label]}
        rows["OpenTURNS FORM-IS"] = [ot_is(ls, "form-is", s) for s in range(repeats)]
        rows["OpenTURNS CE-IS"] = [ot_is(ls, "ce", s) for s in range(repeats)]
        works = {k: float(np.median([r["seconds"] * r["cov"] ** 2 for r in v])) for k, v in rows.items()}
        print(f"   {label}: reference (exact, CoV {ref.cov:.4f}) p_f = {ref.p_f:.5g}")
        for k, v in rows.items():
            pf = np.median([r["p_f"] for r in v])
            err = max(abs(r["p_f"] - ref.p_f) / ref.p_f for r in v)
            trust = "" if "trusted" not in v[0] else f" trusted {all(r['trusted'] for r in v)}"
            cov = np.median([r["cov"] for r in v])
            print(
                f"   {'':9}{k:24} p_f {pf:.4g} (worst rel. err {err:.3f}) CoV {cov:.4f} "
                f"{np.median([r['seconds'] for r in v]) * 1e3:7.1f} ms  work {works[k]:.3g} "
                f"({works[k] / works['pinclear is (new)']:.2f}x new){trust}"
            )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline-ref", default=BASELINE_REF)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--emit", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.emit:
        print(json.dumps(measure(args.repeats)))
        return 0
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"load average {os.getloadavg()[0]:.1f}; python {platform.python_version()}; "
        f"baseline {args.baseline_ref}"
    )
    with tempfile.TemporaryDirectory() as tmp:
        base = _worker(_baseline_tree(args.baseline_ref, tmp), args.repeats)
    new = _worker(str(ROOT), args.repeats)
    sys.path.insert(0, str(ROOT))
    report_form(base, new)
    report_is(base, new, args.repeats)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
