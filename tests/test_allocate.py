"""Tolerance allocation: the allocated file meets the target, cheaper than uniform scaling.

Truths used: ``pinclear pf --clearances allocated.toml`` with the exact method (fresh
seed), and the scaling identity ``p_f(s * clearances, e_max) = p_f(clearances, e_max / s)``
(every screw is linear in the four magnitudes) for the uniform factor.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from pinclear.clearance import ClearanceSpec, JointClearance, parse_clearance_toml
from pinclear.cli import main
from pinclear.decisions.allocate import allocate, clearance_toml
from pinclear.errors import InvalidParameterError
from pinclear.mechanisms import load_mechanism

UR5_POSES = ["0.1,-1.3,1.6,-1.9,-1.5,0.2", "-0.4,-1.0,1.2,-1.6,-1.7,0.0", "0.5,-1.6,1.9,-2.2,-1.3,0.4"]
TARGET = 0.01


def _pf(capsys, toml, q, e_max=None, seed=11) -> dict:
    argv = [
        "pf",
        "ur5",
        f"--q={q}",
        "--method",
        "exact",
        "--target-cov",
        "0.05",
        "--seed",
        str(seed),
        "--json",
    ]
    argv += ["--clearances", str(toml)] if toml else []
    argv += ["--e-max", repr(e_max)] if e_max else []
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


@pytest.fixture(scope="module")
def allocated(tmp_path_factory):
    out = tmp_path_factory.mktemp("alloc")
    argv = ["allocate", "ur5"] + [f"--q={q}" for q in UR5_POSES]
    argv += ["--target-pf", str(TARGET), "--samples", "1024", "--out", str(out), "--json"]
    assert main(argv) == 0
    return out, json.loads((out / "allocation.json").read_text())


def test_allocated_file_meets_the_target_at_every_pose(allocated, capsys):
    out, doc = allocated
    pfs = [_pf(capsys, out / "allocated.toml", q) for q in UR5_POSES]
    for res in pfs:
        assert res["p_f"] - 3.0 * res["std_error"] <= TARGET
    # and the allocation is tight: the worst pose sits on the target, not far below it
    worst = max(pfs, key=lambda r: r["p_f"])
    assert abs(worst["p_f"] - TARGET) <= 3.0 * np.hypot(worst["std_error"], doc["max_pf_std_error"])
    ver = doc["verification"]
    assert len(ver["p_f"]) == len(UR5_POSES) and len(ver["std_error"]) == len(UR5_POSES)
    assert all(se <= 0.05 * p * 1.01 for p, se in zip(ver["p_f"], ver["std_error"], strict=True))


def test_allocation_is_cheaper_than_uniform_scaling(allocated):
    _, doc = allocated
    assert set(doc) >= {"scales", "cost", "max_pf", "max_pf_std_error", "verification", "uniform"}
    assert doc["cost"] < doc["uniform"]["cost"]
    costs = sum(1.0 / s for s in doc["scales"].values())  # default weights c_j = 1
    assert costs == pytest.approx(doc["cost"], rel=1e-12)


def test_uniform_factor_matches_the_e_max_scaling_identity(allocated, capsys):
    _, doc = allocated
    s = doc["uniform"]["scale"]
    # all magnitudes x s  <=>  e_max / s with the paper's clearances: the worst pose hits P
    pfs = [_pf(capsys, None, q, e_max=1e-3 / s, seed=5) for q in UR5_POSES]
    worst = max(pfs, key=lambda r: r["p_f"])
    assert abs(worst["p_f"] - TARGET) <= 4.0 * worst["std_error"] + 0.03 * TARGET


def test_clearance_toml_round_trips():
    spec = ClearanceSpec(
        default=JointClearance(cov=0.25),
        joints={"elbow_joint": JointClearance(beta_xy=1e-3, beta_z=0.0, b_xy=1.234567891e-5, b_z=3e-6)},
        sigma_q=1e-4,
    )
    assert parse_clearance_toml(clearance_toml(spec)) == spec


def test_gri_target_on_the_3r():
    mech = load_mechanism("paper_3r")
    qs = [[0.3, -1.0, -1.2], [0.0, -0.6, -1.8], [-0.5, -1.3, -0.9], [0.2, -0.8, -1.5]]
    res = allocate(mech, qs, target_gri=0.02, weights=[1, 2, 1, 1], n_samples=1024, seed=3)
    ver = res.verification
    assert ver.gri - 3.0 * ver.gri_std_error <= 0.02
    assert res.gri == pytest.approx(0.02, rel=1e-3)  # the constraint binds on the CRN estimate
    assert res.cost <= res.uniform.cost * (1 + 1e-9)


def test_separate_factors_and_callable_cost():
    mech = load_mechanism("paper_3r")
    qs = [[0.3, -1.0, -1.2], [0.0, -0.6, -1.8]]

    def cost(rot, trans):  # translation tolerances twice as expensive
        return float(np.sum(1.0 / rot + 2.0 / trans))

    res = allocate(mech, qs, target_pf=0.01, cost=cost, separate=True, n_samples=512, seed=1)
    assert res.translation.shape == res.rotation.shape == (3,)
    assert res.cost == pytest.approx(cost(res.rotation, res.translation))
    assert max(res.verification.p_f) - 3 * max(res.verification.std_error) <= 0.01
    assert set(res.to_dict()["scales"]["joint1"]) == {"rotation", "translation"}


def test_bad_input_is_refused():
    mech = load_mechanism("paper_3r")
    with pytest.raises(InvalidParameterError, match="target_pf"):
        allocate(mech, [[0.3, -1.0, -1.2]], target_pf=1.5)
    with pytest.raises(InvalidParameterError, match="cannot be met"):
        allocate(mech, [[0.3, -1.0, -1.2]], target_pf=1e-6, bounds=(0.9, 4.0), n_samples=256)
    with pytest.raises(InvalidParameterError, match="not a clearance joint"):
        allocate(mech, [[0.3, -1.0, -1.2]], target_pf=0.01, cost={"nope": 1.0})


def test_cli_errors_exit_2(tmp_path, capsys):
    argv = ["allocate", "paper_3r", "--q=0.3,-1.0,-1.2", "--target-pf", "2", "--out", str(tmp_path)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "target_pf" in err


def test_closed_chain_5r_at_two_poses():
    """5R at two points: the allocated spec meets the target under an independent, much
    larger plain Monte Carlo, and the uniform factor obeys the e_max scaling identity."""
    from pinclear.reliability.mc import monte_carlo

    mech = load_mechanism("paper_5r", e_max=3e-4)
    qs = [mech.pose({"point": p}).q for p in ([0.0, 0.15], [0.03, 0.17])]
    target = 0.05
    res = allocate(mech, qs, target_pf=target, n_samples=1024, seed=2)
    assert res.cost <= res.uniform.cost * (1 + 1e-9)
    allocated = load_mechanism("paper_5r", e_max=3e-4, clearance=res.clearance)
    n = 200_000
    pfs = [monte_carlo(allocated.limit_state_at(q), n_samples=n, seed=9).p_f for q in qs]
    ses = [np.sqrt(p * (1 - p) / n) for p in pfs]
    assert all(p - 3 * s <= target for p, s in zip(pfs, ses, strict=True))
    # the exact-method verification agrees with the independent Monte Carlo
    for p, s, v, vs in zip(pfs, ses, res.verification.p_f, res.verification.std_error, strict=True):
        assert abs(p - v) <= 3 * np.hypot(s, vs)
    worst = int(np.argmax(pfs))  # the binding pose sits on the target within the CRN error
    assert abs(pfs[worst] - target) <= 3 * np.hypot(ses[worst], res.p_f_std_error[worst])
    # uniform factor s: all magnitudes x s  <=>  e_max / s with the original clearances
    s = res.uniform.scale
    scaled = load_mechanism("paper_5r", e_max=3e-4 / s)
    worst_u = max(monte_carlo(scaled.limit_state_at(q), n_samples=n, seed=4).p_f for q in qs)
    # (the factor was bracketed on the same common numbers: their standard error applies)
    assert abs(worst_u - target) <= 3 * np.hypot(np.sqrt(target / n), max(res.p_f_std_error))
