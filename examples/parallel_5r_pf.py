"""p_f of the paper's 5R five-bar at one end-effector point, both propagation rules."""

from pinclear import load_mechanism
from pinclear.reliability.mc import monte_carlo

for rule in ("closure", "paper"):
    mech = load_mechanism("paper_5r", rule=rule)
    pose = mech.pose({"point": [0.0, 0.13]})
    ls, info = mech.limit_state_at(pose.q), pose.info
    res = monte_carlo(ls, n_samples=50_000, seed=0)
    print(f"{rule:8s} p_f = {res.p_f:.4g} +- {res.std_error:.2g}  near_singular={info['near_singular']}")
