"""The checks and helpers several callers share: each refuses the case it guards against
(the file that cannot be read, the loaded pose of another model, the loaded limit state
given to a random-contact sensitivity, the output in a missing directory) with the
message naming it, and lets the good case through."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest

from pinclear._io import check_output_dir, check_output_file
from pinclear._toml import read_toml_text
from pinclear.clearance import load_clearance_toml
from pinclear.decisions.task_loaded import check_loaded_model
from pinclear.errors import ClearanceSpecError, InvalidParameterError, OutputError, ReliabilityError
from pinclear.loads import LoadSpecError
from pinclear.loads.spec import load_load_toml
from pinclear.paper.studies.common import write_summary
from pinclear.paper.studies.staged import design_pilot
from pinclear.reliability.batch_loaded import loaded_model_differs
from pinclear.reliability.sensitivity_common import _random_contact


def _loaded(e_max=1e-3, sigma_q=0.0, contact="loaded", means=(1.0, 2.0)):
    clearances = SimpleNamespace(
        contact=contact, means=np.array(means), cov=np.eye(2), sigma_q=np.array([sigma_q, sigma_q])
    )
    return SimpleNamespace(clearances=clearances, e_max=e_max, component="translation")


def test_a_toml_file_that_cannot_be_read_or_is_not_utf8_is_named_with_its_kind(tmp_path):
    missing = tmp_path / "none.toml"
    with pytest.raises(LoadSpecError, match=f'load file "{missing}" cannot be read'):
        load_load_toml(missing)
    with pytest.raises(ClearanceSpecError, match=f'clearance file "{missing}" cannot be read'):
        load_clearance_toml(missing)
    latin = tmp_path / "latin.toml"
    latin.write_bytes("joint = 'caf\u00e9'\n".encode("latin-1"))
    with pytest.raises(InvalidParameterError, match=f'study file "{latin}" is not UTF-8 text'):
        read_toml_text(latin, "study", InvalidParameterError)
    good = tmp_path / "good.toml"
    good.write_text("[load]\n", encoding="utf-8")
    assert read_toml_text(good, "load", LoadSpecError) == "[load]\n"


def test_a_loaded_pose_of_another_model_is_found_and_refused():
    first = _loaded()
    assert not loaded_model_differs(_loaded(), first)
    assert loaded_model_differs(_loaded(e_max=2e-3), first)
    assert loaded_model_differs(_loaded(means=(1.0, 3.0)), first)
    assert loaded_model_differs(_loaded(contact=None), first)
    assert loaded_model_differs(SimpleNamespace(e_max=1e-3, component="translation"), first)
    # the joint-angle noise counts only when asked
    assert loaded_model_differs(_loaded(sigma_q=1e-3), first)
    assert not loaded_model_differs(_loaded(sigma_q=1e-3), first, sigma_q=False)
    check_loaded_model([first, _loaded()])
    with pytest.raises(ReliabilityError, match="limit state 2 differs from limit state 0.*task needs one"):
        check_loaded_model([first, _loaded(), _loaded(e_max=2e-3)])


def test_a_loaded_limit_state_is_refused_by_the_random_contact_sensitivities():
    _random_contact(SimpleNamespace(clearances=SimpleNamespace(contact=None)), "variance shares")
    with pytest.raises(ReliabilityError, match="^variance shares take the random contact.*dpf_dmass$"):
        _random_contact(SimpleNamespace(clearances=SimpleNamespace(contact="loaded")), "variance shares")


def test_an_output_in_a_missing_directory_is_refused_naming_it(tmp_path):
    target = tmp_path / "no" / "plot.png"
    with pytest.raises(OutputError, match=f'plot "{target}": directory "{target.parent}" does not exist'):
        check_output_file(target, "plot")
    with pytest.raises(OutputError, match=f'out="{target}": directory "{target.parent}" does not exist'):
        check_output_dir(target, {})
    assert check_output_file(tmp_path / "plot.png", "plot") == tmp_path / "plot.png"


def test_the_design_pilot_runs_designs_spread_from_first_to_last():
    ran = []
    pilot = design_pilot(list(range(10)), lambda payload, n: ran.append((payload, n)))
    pilot(4, 50)
    assert ran == [(0, 50), (3, 50), (6, 50), (9, 50)]
    ran.clear()
    pilot(1, 7)
    assert ran == [(0, 7)]


def test_the_summary_is_indented_json_with_numpy_scalars_as_floats(tmp_path):
    write_summary(tmp_path, {"gri": np.float32(0.5), "n": 3})
    text = (tmp_path / "summary.json").read_text(encoding="utf-8")
    assert text == json.dumps({"gri": 0.5, "n": 3}, indent=2)
