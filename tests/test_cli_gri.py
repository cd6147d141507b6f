"""``pinclear gri``, ``pinclear sweep`` and ``pinclear paper 3r --quick``."""

import csv
import json
from pathlib import Path

import pytest

from pinclear.cli import main

EXAMPLES = Path(__file__).resolve().parent.parent / "examples" / "studies"


def test_gri_json_torus(capsys):
    rc = main(
        [
            "gri",
            "paper_3r",
            "--paper-torus",
            "0.15,0.10",
            "--n",
            "2,4,6",
            "--samples",
            "5000",
            "--e-max",
            "5e-4",
            "--json",
            "--quiet",
        ]
    )
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out["n_points"] == 48
    assert out["weight_sum"] == pytest.approx(out["volume"], rel=1e-12)
    # the same GRI by hand: IK of every torus point, per-pose Monte Carlo on the same seed
    # (float64), weighted mean; and the GCI as the weighted mean of 1/cond(J_t)
    import numpy as np

    from pinclear import SerialMechanism, load_robot
    from pinclear.mechanisms.serial.propagation import frame_position_jacobian
    from pinclear.paper import paper_3r_torus
    from pinclear.reliability.mc import monte_carlo

    robot = load_robot("paper_3r")
    quad = paper_3r_torus(0.15, 0.10, n=(2, 4, 6)).quadrature()
    mech = SerialMechanism(robot.model, "ee", e_max=5e-4)
    qs = mech.configurations(quad.points).configurations
    pf = np.array([monte_carlo(mech.limit_state_at(q), n_samples=5000, seed=0).p_f for q in qs])
    w = quad.weights / quad.weights.sum()
    se = np.sqrt(np.sum(w**2 * pf * (1 - pf) / 5000))  # float32 vs float64: a few flips at most
    assert abs(out["gri"] - float(w @ pf)) < 4.5 * se + 1e-12
    dex = [1 / np.linalg.cond(frame_position_jacobian(robot.model, robot.data, q, "ee")) for q in qs]
    assert out["gci"] == pytest.approx(float(w @ np.array(dex)), rel=1e-9)


def test_gri_study_file(capsys):
    rc = main(
        [
            "gri",
            "--study",
            str(EXAMPLES / "paper_3r_torus.toml"),
            "--samples",
            "2000",
            "--n",
            "2,4,4",
            "--json",
        ]
    )
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out["method"] == "mc" and out["n_samples"] == 2000 and out["n_points"] == 32


def test_gri_unreachable_region_is_a_clear_error(capsys):
    rc = main(["gri", "paper_3r", "--box", "0.5,0.5,0.5,0.6,0.6,0.6", "--n", "2", "--quiet"])
    assert rc == 2
    err = capsys.readouterr().err
    assert "8 of 8 workspace points have no inverse-kinematics solution" in err


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["gri", "paper_3r"], "no region given"),
        (["gri", "paper_3r", "--box", "0,0,0,0,1,1"], "Box is empty along axis x"),
        (["gri", "paper_3r", "--sphere", "0,0,0"], "needs 4 numbers"),
        (["gri", "paper_3r", "--torus", "0.1,0.2,90"], "must not exceed c_w"),
    ],
)
def test_gri_bad_input(capsys, argv, needle):
    assert main(argv) == 2
    assert needle in capsys.readouterr().err


def test_sweep_cli(tmp_path, capsys):
    study = tmp_path / "s.toml"
    study.write_text(
        'samples = 2000\n[sweep]\nfamily = "paper_3r"\nvalues = [0.1, 0.3]\n'
        'region_n = [1, 4, 4]\ncsv = "out.csv"\n'
    )
    assert main(["sweep", str(study), "--out", str(tmp_path / "out"), "--json"]) == 0
    rows = list(csv.DictReader((tmp_path / "out" / "out.csv").open()))
    assert [float(r["t"]) for r in rows] == [0.1, 0.3]
    bad = tmp_path / "b.toml"
    bad.write_text("[sweep]\nvalues = [0.1, 0.4]\n")
    assert main(["sweep", str(bad)]) == 2
    assert "t must be in (0, 0.353553)" in capsys.readouterr().err


def test_paper_3r_quick(tmp_path):
    assert main(["paper", "3r", "--out", str(tmp_path), "--quick", "--quiet", "--samples", "5000"]) == 0
    lines = (tmp_path / "gri_vs_t.csv").read_text().splitlines()
    header = [ln for ln in lines if ln.startswith("#")]
    assert "# method: mc" in header and "# samples: 5000" in header and "# e_max: 0.001" in header
    rows = list(csv.DictReader(ln for ln in lines if not ln.startswith("#")))
    assert list(rows[0]) == ["t", "a2", "d4", "gri", "gri_std_error", "gci"]
    for name in ("fig5_pf_map.png", "fig6_dexterity_map.png", "fig8_gri_gci.png"):
        assert (tmp_path / name).stat().st_size > 10_000
    summary = json.loads((tmp_path / "summary.json").read_text())
    trend = summary["maps"]["pf_trend"]["a"]
    assert trend["mean_pf_outer_third"] > trend["mean_pf_inner_third"]
