"""The ``pinclear pf`` command: JSON output, human output, and one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from pinclear.cli import main

ROOT = Path(__file__).resolve().parents[1]
URDF = str(ROOT / "urdf" / "paper_3r.urdf")


def test_json_output_has_the_documented_keys(capsys):
    assert main(["pf", URDF, "--frame", "ee", "--q", "0.3,-1.0,-1.2", "--samples", "20000", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in (
        "p_f",
        "std_error",
        "ci95",
        "n_samples",
        "method",
        "seconds",
        "beta",
        "design_points",
        "n_evaluations",
        "diagnostics",
    ):
        assert key in out
    assert out["n_samples"] == 20000 and out["method"] == "mc"
    assert out["ci95"][0] <= out["p_f"] <= out["ci95"][1]


def test_cli_matches_the_library(capsys):
    import pinclear

    main(
        [
            "pf",
            "paper_3r",
            "--q",
            "0.3,-1.0,-1.2",
            "--samples",
            "10000",
            "--seed",
            "3",
            "--cov",
            "0.2",
            "--e-max",
            "8e-4",
            "--json",
        ]
    )
    out = json.loads(capsys.readouterr().out)
    robot = pinclear.load_robot("paper_3r")
    res = pinclear.failure_probability(
        robot.model,
        robot.data,
        [0.3, -1.0, -1.2],
        "ee",
        clearance=pinclear.ClearanceSpec().with_cov(0.2),
        e_max=8e-4,
        n_samples=10000,
        seed=3,
    )
    assert out["p_f"] == res.p_f


def test_clearance_file_is_used(tmp_path, capsys):
    toml = tmp_path / "c.toml"
    toml.write_text("[default]\nb_xy = 1e-4\nb_z = 1e-4\n")
    main(["pf", "paper_3r", "--q", "0.3,-1.0,-1.2", "--samples", "10000", "--json"])
    base = json.loads(capsys.readouterr().out)["p_f"]
    main(
        ["pf", "paper_3r", "--q", "0.3,-1.0,-1.2", "--samples", "10000", "--json", "--clearances", str(toml)]
    )
    bigger = json.loads(capsys.readouterr().out)["p_f"]
    assert bigger > base


def test_human_summary(capsys):
    assert main(["pf", "paper_3r", "--q", "0.3,-1.0,-1.2", "--samples", "5000"]) == 0
    out = capsys.readouterr().out
    assert "p_f" in out and "95% CI" in out and "cov 0.3333" in out


@pytest.mark.parametrize(
    "argv, message",
    [
        (["pf", "paper_3r", "--q", "0.3,-1.0"], "needs 3"),
        (["pf", "paper_3r", "--q", "0.3,nan,1"], "finite"),
        (["pf", "paper_3r", "--q", "0.3,x,1"], "not a number"),
        (["pf", "paper_3r", "--q", "0,0,0", "--frame", "hand"], "valid frames"),
        (["pf", "paper_3r", "--q", "0,0,0", "--e-max", "0"], "e_max"),
        (["pf", "paper_3r", "--q", "0,0,0", "--cov", "-1"], "--cov"),
        (["pf", "nope", "--q", "0,0,0"], "known names"),
        (["pf", "paper_3r", "--q", "0,0,0", "--clearances", "/no/such.toml"], "cannot be read"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and err.count("\n") == 1


def test_console_script_runs_and_fails_cleanly():
    ok = subprocess.run(
        [
            sys.executable,
            "-m",
            "pinclear",
            "pf",
            URDF,
            "--frame",
            "ee",
            "--q",
            "0.3,-1.0,-1.2",
            "--samples",
            "2000",
        ],
        capture_output=True,
        text=True,
    )
    assert ok.returncode == 0, ok.stderr
    bad = subprocess.run(
        [sys.executable, "-m", "pinclear", "pf", URDF, "--q", "1"], capture_output=True, text=True
    )
    assert bad.returncode == 2 and "Traceback" not in bad.stderr


@pytest.mark.parametrize(
    "argv, message",
    [
        (["pf", "paper_3r", "--q", "0,0,0", "--frame", "base"], "no joint with clearance"),
        (["pf", "paper_3r", "--q", "0,0,0", "--samples", "0"], "--samples: '0' is not an integer >= 1"),
        (["pf", "paper_3r", "--q", "0,0,0", "--max-samples", "10"], "give --target-cov"),
        (
            ["pf", "paper_3r", "--q", "0,0,0", "--method", "form", "--samples", "10"],
            "does not apply to method 'form'",
        ),
        (
            ["paper", "3r", "--out", "/tmp/pinclear-test-never", "--samples", "0"],
            "--samples: '0' is not an integer >= 1",
        ),
    ],
)
def test_more_bad_input(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_binary_clearance_file_is_a_clear_error(tmp_path, capsys):
    binary = tmp_path / "c.toml"
    binary.write_bytes(b"\xff\xfe\x00")
    assert main(["pf", "paper_3r", "--q", "0,0,0", "--clearances", str(binary)]) == 2
    assert "not UTF-8" in capsys.readouterr().err


def test_samples_mean_angle_samples_for_the_exact_method(capsys):
    assert (
        main(["pf", "paper_3r", "--q", "0.3,-1.0,-1.2", "--method", "exact", "--samples", "512", "--json"])
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert out["method"] == "exact" and out["n_samples"] >= 512


def test_command_line_wins_over_the_study_file(tmp_path, capsys):
    study = tmp_path / "s.toml"
    study.write_text(
        'robot = "paper_3r"\ne_max = 5e-5\ncomponent = "rotation"\n'
        '[region]\ntype = "points"\npoints = [[0.2, 0.0, 0.0]]\n'
    )
    assert main(["gri", "--study", str(study), "--samples", "2000", "--json", "--quiet"]) == 0
    from_study = json.loads(capsys.readouterr().out)
    assert from_study["e_max"] == 5e-5
    assert (
        main(
            [
                "gri",
                "--study",
                str(study),
                "--samples",
                "2000",
                "--e-max",
                "1e-3",
                "--component",
                "translation",
                "--json",
                "--quiet",
            ]
        )
        == 0
    )
    from_cli = json.loads(capsys.readouterr().out)
    assert from_cli["e_max"] == 1e-3 and from_cli["component"] == "translation"


def test_the_console_entry_returns_mains_status_with_its_output_whole():
    """The installed command's entry returns main's status, writes its whole output, and
    leaves the exit's final garbage collection nothing to scan (``gc.freeze``)."""
    import gc
    import os

    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": str(root), "OPENBLAS_NUM_THREADS": "1"}
    argv = ["pinclear", "pf", URDF, "--frame", "ee", "--q", "0.3,-1.0,-1.2", "--samples", "2000", "--json"]
    probe = (
        "import gc, sys\nfrom pinclear.cli import console\n"
        f"sys.argv = {argv!r}\nstatus = console()\n"
        "print(status, gc.get_freeze_count() > 0, file=sys.stderr)"
    )
    out = subprocess.run([sys.executable, "-c", probe], cwd=root, env=env, capture_output=True, text=True)
    assert out.stderr.strip().splitlines()[-1] == "0 True"
    assert json.loads(out.stdout)["command"] == "pf"
    assert gc.get_freeze_count() == 0  # (this test process itself is left alone)


def test_the_installed_command_is_the_console_entry():
    from pinclear._toml import load_toml

    root = Path(__file__).resolve().parents[1]
    scripts = load_toml(root / "pyproject.toml")["project"]["scripts"]
    assert scripts == {"pinclear": "pinclear.cli:console"}
    assert "console()" in (root / "pinclear" / "__main__.py").read_text()
