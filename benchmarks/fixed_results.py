"""Fixed-seed results of every method, for checking that a refactor changes no number.

Twenty-two results: mc, is, exact, form and sorm at three 3R poses; mc, exact and form
at one UR5 pose; one GRI over the paper's torus; the 5R under both propagation rules
(mc) and the exact method (closure rule). Identical seeds must give identical numbers
before and after a change that is not meant to change results.

Usage:
    python benchmarks/fixed_results.py OUT.json              # write the results
    python benchmarks/fixed_results.py OUT.json --compare OLD.json  # and diff them
"""

from __future__ import annotations

import argparse
import json
import math

import pinclear
from pinclear.paper import paper_3r_torus

POSES_3R = {
    "3r_a": [0.0, math.radians(-45.0), math.radians(-90.0)],
    "3r_b": [0.0, math.radians(-90.0), 0.0],
    "3r_c": [0.3, -1.0, -1.2],
}
OPTIONS = {
    "mc": {"n_samples": 200_000, "seed": 1},
    "is": {"seed": 1},
    "exact": {"seed": 1},
    "form": {"seed": 1},
    "sorm": {"seed": 1},
}


def _record(res) -> dict:
    out = {"p_f": float(res.p_f), "n_samples": res.n_samples, "n_evaluations": res.n_evaluations}
    for key in ("std_error", "beta"):
        value = getattr(res, key)
        if value is not None:
            out[key] = float(value)
    return out


def results() -> dict:
    out = {}
    for name, q in POSES_3R.items():
        ls = pinclear.load_mechanism("paper_3r").limit_state_at(q)
        for method, opts in OPTIONS.items():
            out[f"{name}/{method}"] = _record(pinclear.estimate(ls, method, **opts))
    ur5 = pinclear.load_mechanism("ur5")
    ls = ur5.limit_state_at([0, -1.2, 1.4, -0.6, 1.3, 0.2])
    for method in ("mc", "exact", "form"):
        out[f"ur5/{method}"] = _record(pinclear.estimate(ls, method, **OPTIONS[method]))
    mech = pinclear.load_mechanism("paper_3r")
    g = pinclear.workspace_gri(mech, paper_3r_torus(0.15, 0.10), method="mc", n_samples=20_000, seed=3)
    out["gri/mc"] = {"gri": float(g.gri), "std_error": float(g.std_error), "gci": float(g.gci)}
    for rule in ("closure", "paper"):
        m5 = pinclear.load_mechanism("paper_5r", rule=rule, e_max=2e-4)
        ls5 = m5.limit_state_at(m5.pose([1.9, 1.2]).q)
        out[f"5r/{rule}/mc"] = _record(pinclear.estimate(ls5, "mc", n_samples=100_000, seed=2))
        if rule == "closure":
            out["5r/closure/exact"] = _record(pinclear.estimate(ls5, "exact", seed=2))
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", help="JSON file to write the results to")
    parser.add_argument("--compare", help="an earlier JSON file of this script to diff against")
    args = parser.parse_args(argv)
    res = results()
    with open(args.out, "w") as fh:
        json.dump(res, fh, indent=1, sort_keys=True)
    if args.compare:
        with open(args.compare) as fh:
            old = json.load(fh)
        differ = [k for k in sorted(set(old) | set(res)) if old.get(k) != res.get(k)]
        for k in differ:
            print(f"DIFF {k}: {old.get(k)} -> {res.get(k)}")
        print(f"{len(res)} results, {len(differ)} differ")
        return 1 if differ else 0
    for k, v in res.items():
        print(k, v)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
