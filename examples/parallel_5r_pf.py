"""p_f of the paper's 5R five-bar at one end-effector point, both propagation rules."""

import argparse

from pinclear import load_mechanism
from pinclear.reliability.mc import monte_carlo


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument(
        "--point",
        default="0.0,0.13",
        metavar="X,Y",
        help="end-effector point in the five-bar's plane [m] (default 0.0,0.13)",
    )
    parser.add_argument(
        "--samples",
        type=int,
        default=50_000,
        metavar="N",
        help="Monte Carlo samples, a count (default 50000)",
    )
    parser.add_argument(
        "--seed", type=int, default=0, metavar="S", help="random seed, an integer >= 0 (default 0)"
    )
    args = parser.parse_args(argv)
    point = [float(v) for v in args.point.split(",")]
    for rule in ("closure", "paper"):
        mech = load_mechanism("paper_5r", rule=rule)
        pose = mech.pose({"point": point})
        ls, info = mech.limit_state_at(pose.q), pose.info
        res = monte_carlo(ls, n_samples=args.samples, seed=args.seed)
        print(f"{rule:8s} p_f = {res.p_f:.4g} +- {res.std_error:.2g}  near_singular={info['near_singular']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
