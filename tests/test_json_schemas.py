"""Every command's ``--json`` validates against the JSON Schema shipped for it, and the
schemas refuse documents outside the shared vocabulary (negative controls)."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import jsonschema
import pytest

from pinclear.clearance import ClearanceSpec
from pinclear.cli import main
from pinclear.cli.output import RESULT_COMMANDS, result_document, schema

Q3R = "--q=0.3,-1.0,-1.2"


def _validate(command: str, doc) -> None:
    jsonschema.Draft202012Validator(schema(command)).validate(doc)


def _run_json(capsys, argv: list[str], status: int = 0):
    assert main(argv) == status, capsys.readouterr().err
    return json.loads(capsys.readouterr().out)


@pytest.fixture(scope="module")
def sweep_study(tmp_path_factory):
    d = tmp_path_factory.mktemp("sweep")
    (d / "s.toml").write_text(
        'samples = 500\n[sweep]\nfamily = "paper_3r"\nvalues = [0.1, 0.3]\n'
        'region_n = [1, 2, 2]\ncsv = "out.csv"\n'
    )
    return d


@pytest.mark.parametrize("command", RESULT_COMMANDS)
def test_every_shipped_schema_is_a_valid_json_schema(command):
    jsonschema.Draft202012Validator.check_schema(schema(command))


@pytest.mark.parametrize(
    "argv",
    [
        ["pf", "paper_3r", Q3R, "--samples", "1000"],
        ["pf", "paper_3r", Q3R, "--method", "form"],
        ["pf", "paper_3r", Q3R, "--samples", "1000", "--model", "nonlinear"],
        ["pf", "paper_5r", "--q=1.9,1.2", "--samples", "500", "--e-max", "2e-4"],
        ["pf", "paper_3r", Q3R, "--samples", "500", "--component", "rotation", "--e-max", "1e-3"],
    ],
    ids=["mc", "form", "nonlinear", "closed-chain", "rotation"],
)
def test_pf_json_validates(capsys, argv):
    doc = _run_json(capsys, [*argv, "--json"])
    _validate("pf", doc)
    assert doc["robot"] == argv[1]


def test_closed_chain_speaks_robot_and_frame(capsys):
    doc = _run_json(capsys, ["pf", "paper_5r", "--q=1.9,1.2", "--samples", "200", "--json"])
    assert doc["frame"] == "chain2_P" and "mechanism" not in doc and "ee_frame" not in doc


def test_gri_json_validates(capsys):
    argv = ["gri", "paper_3r", "--paper-torus", "0.2,0.2", "--n", "1,2,2", "--samples", "500", "--json"]
    _validate("gri", _run_json(capsys, [*argv, "--quiet"]))


def test_sweep_json_validates(capsys, sweep_study):
    argv = ["sweep", str(sweep_study / "s.toml"), "--out", str(sweep_study / "out"), "--json", "--quiet"]
    _validate("sweep", _run_json(capsys, argv))


@pytest.mark.parametrize(
    "where", [[Q3R], ["--paper-torus", "0.2,0.2", "--n", "1,2,2"]], ids=["pose", "region"]
)
def test_sensitivity_json_validates(capsys, where):
    doc = _run_json(capsys, ["sensitivity", "paper_3r", *where, "--samples", "2000", "--json"])
    _validate("sensitivity", doc)
    assert doc["clearance_cov"] == [doc["clearance"]["default"]["cov"]] * 3


def test_task_json_validates(capsys, tmp_path):
    traj = tmp_path / "t.csv"
    traj.write_text("0.3,-1.0,-1.2\n0.4,-1.0,-1.2\n")
    argv = ["task", "paper_3r", "--trajectory", str(traj), "--samples", "2000", "--json"]
    _validate("task", _run_json(capsys, argv))


def test_allocate_json_validates(capsys, tmp_path):
    argv = ["allocate", "paper_3r", Q3R, "--target-pf", "1e-1", "--samples", "256"]
    argv += ["--out", str(tmp_path / "a"), "--json", "--quiet"]
    assert main(argv) in (0, 3)  # 3: no allocation at this size; its document still validates
    _validate("allocate", json.loads(capsys.readouterr().out))


def test_optimize_json_validates(capsys, tmp_path):
    study = tmp_path / "o.toml"
    study.write_text(
        "e_max = 1e-3\nseed = 0\nsamples = 64\nverify_samples = 32\nsweep_samples = 500\n"
        '[design]\nfamily = "paper_3r"\nobjective = "gri"\nregion_n = [1, 2, 3]\n'
        "[design.variables]\nt = { bounds = [0.03, 0.33] }\n"
    )
    assert main(["optimize", str(study), "--out", str(tmp_path / "o"), "--json", "--quiet"]) in (0, 3)
    doc = json.loads(capsys.readouterr().out)
    _validate("optimize", doc)
    # the family's name, its end effector and the paper's clearances (the study sets none)
    header = {
        "command": "optimize",
        "robot": "paper_3r",
        "frame": "ee",
        "clearance": ClearanceSpec().to_dict(),
    }
    assert {k: doc[k] for k in header} == header
    assert list(doc)[:4] == list(header)
    # the file under --out is the same document (without the list of files)
    (written,) = (p for p in map(Path, doc["files"]) if p.suffix == ".json")
    assert json.loads(written.read_text()) == {k: v for k, v in doc.items() if k != "files"}


def test_optimize_json_of_a_urdf_study_speaks_as_pf_does(capsys, tmp_path):
    """A URDF design study: ``robot`` is the study's robot, and the header is the one
    ``pf`` writes for that robot (same frame, same clearance spec)."""
    study = tmp_path / "u.toml"
    study.write_text(
        'robot = "ur5"\ne_max = 1e-3\nseed = 0\nsamples = 32\nverify_samples = 16\n'
        '[region]\ntype = "points"\npoints = [[0.4, 0.1, 0.3]]\n'
        '[design.variables]\nupper = { joint = "elbow_joint", origin = "xyz[2]", bounds = [0.3, 0.5] }\n'
    )
    argv = ["optimize", str(study), "--max-iterations", "2", "--json", "--quiet"]
    assert main(argv) in (0, 3)
    doc = json.loads(capsys.readouterr().out)
    _validate("optimize", doc)
    pf = _run_json(capsys, ["pf", "ur5", "--q=0,-1,1,0,1,0", "--samples", "100", "--json"])
    assert {k: doc[k] for k in ("robot", "frame", "clearance")} == {
        k: pf[k] for k in ("robot", "frame", "clearance")
    }


def test_robots_json_validates(capsys):
    _validate("robots", _run_json(capsys, ["robots", "--json"]))


# --- negative controls: the schemas refuse what is outside the vocabulary ---------------


@pytest.fixture(scope="module")
def pf_doc():
    return result_document(
        "pf",
        {
            "method": "mc",
            "p_f": 0.1,
            "std_error": 0.01,
            "cov": 0.1,
            "n_samples": 100,
            "seconds": 0.0,
            "e_max": 1e-3,
            "component": "translation",
            "diagnostics": {"trusted": True, "warnings": []},
            "model": "linear",
            "q_given": [0.0],
        },  # fmt: skip
        robot="paper_3r",
        frame="ee",
        clearance={
            "default": {
                "beta_xy_deg": 0.1,
                "beta_z_deg": 0.05,
                "gamma_deg": 180.0,
                "b_xy": 5e-5,
                "b_z": 5e-5,
                "cov": 1 / 3,
            },
            "joints": {},
        },  # fmt: skip
    )


def test_a_complete_document_validates(pf_doc):
    _validate("pf", pf_doc)
    assert pf_doc["estimate_cov"] == 0.1 and "cov" not in pf_doc


@pytest.mark.parametrize("key", ["robot", "frame", "clearance", "command", "p_f", "estimate_cov"])
def test_a_document_missing_a_required_key_fails(pf_doc, key):
    bad = copy.deepcopy(pf_doc)
    del bad[key]
    with pytest.raises(jsonschema.ValidationError, match=key):
        _validate("pf", bad)


@pytest.fixture(scope="module")
def optimize_doc():
    body = {"variables": {"t": 0.18}, "objective": 1e-4, "converged": True, "failure": None, "files": []}
    return result_document(
        "optimize", body, robot="paper_3r", frame="ee", clearance=ClearanceSpec().to_dict()
    )


def test_a_complete_optimize_document_validates_and_another_command_fails(optimize_doc):
    _validate("optimize", optimize_doc)
    with pytest.raises(jsonschema.ValidationError):
        _validate("optimize", {**optimize_doc, "command": "allocate"})


@pytest.mark.parametrize("key", ["robot", "frame", "clearance", "command"])
def test_an_optimize_document_missing_a_header_key_fails(optimize_doc, key):
    bad = copy.deepcopy(optimize_doc)
    del bad[key]
    with pytest.raises(jsonschema.ValidationError, match=key):
        _validate("optimize", bad)


@pytest.mark.parametrize("old, value", [("cov", 0.1), ("mechanism", "paper_5r"), ("ee_frame", "chain2_P")])
def test_a_word_of_another_vocabulary_fails(pf_doc, old, value):
    with pytest.raises(jsonschema.ValidationError):
        _validate("pf", {**pf_doc, old: value})


def test_a_probability_above_one_and_another_command_fail(pf_doc):
    with pytest.raises(jsonschema.ValidationError):
        _validate("pf", {**pf_doc, "p_f": 1.5})
    with pytest.raises(jsonschema.ValidationError):
        _validate("pf", {**pf_doc, "command": "gri"})


def test_result_document_renames_into_the_vocabulary():
    doc = result_document(
        "sensitivity",
        {"cov": [0.3, 0.3], "mechanism": "m", "ee_frame": "f", "p_f": 0.5},
        robot="m",
        frame="f",
        clearance=None,
    )
    assert list(doc)[:4] == ["command", "robot", "frame", "clearance"]
    assert doc["clearance_cov"] == [0.3, 0.3] and "mechanism" not in doc and "ee_frame" not in doc


def test_an_unknown_command_has_no_schema():
    from pinclear.errors import PinclearError

    with pytest.raises(PinclearError, match="no schema"):
        schema("view")


def test_iso9283_json_validates(capsys):
    argv = ["iso9283", "paper_3r", Q3R, "--q=0.2,-0.9,-1.1", "--contact", "random", "--fleet", "5", "--json"]
    doc = _run_json(capsys, argv)
    _validate("iso9283", doc)
    broken = copy.deepcopy(doc)
    del broken["contacts"]["random"]["worst_pose"]["rp_m"]
    with pytest.raises(jsonschema.ValidationError):
        _validate("iso9283", broken)


def test_paper_json_validates(capsys, tmp_path):
    doc = _run_json(capsys, ["paper", "cpm", "--quick", "--out", str(tmp_path / "cpm"), "--json"])
    _validate("paper", doc)
    with pytest.raises(jsonschema.ValidationError):
        _validate("paper", {k: v for k, v in doc.items() if k != "settings"})
