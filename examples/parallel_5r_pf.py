"""p_f of the paper's 5R five-bar at one end-effector point, both propagation rules."""

from pinclear.closed import cli_limit_state
from pinclear.reliability.mc import monte_carlo

for rule in ("closure", "paper"):
    ls, info = cli_limit_state("paper_5r", q_or_point={"point": [0.0, 0.13]}, rule=rule)
    res = monte_carlo(ls, n_samples=50_000, seed=0)
    print(f"{rule:8s} p_f = {res.p_f:.4g} +- {res.std_error:.2g}  near_singular={info['near_singular']}")
