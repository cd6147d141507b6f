"""Design sweeps of the paper's 3R."""

import math

import numpy as np
import pytest

from pinclear.design import sweep
from pinclear.errors import InvalidParameterError
from pinclear.paper.family import paper_3r_family, paper_3r_lengths


def test_lengths_follow_constraint():
    a2, d4 = paper_3r_lengths(0.1768)
    assert a2 == pytest.approx(0.1768 / math.sqrt(2)) and a2 + d4 == pytest.approx(0.25)


@pytest.mark.parametrize("t", [0.0, -0.1, math.sqrt(2) * 0.25, 0.4, float("nan")])
def test_invalid_lengths_raise(t):
    with pytest.raises(InvalidParameterError, match="t must be in"):
        paper_3r_lengths(t)


def test_invalid_sweep_value_fails_before_any_work():
    with pytest.raises(InvalidParameterError):
        sweep("t", [0.1, 0.5], paper_3r_family(region_n=(1, 2, 2)), n_samples=100)


def test_sweep_shares_samples_and_writes_csv(tmp_path):
    fam = paper_3r_family(region_n=(2, 4, 6), e_max=5e-4)
    res = sweep("t", [0.1, 0.25], fam, n_samples=4000, seed=4)
    again = sweep("t", [0.25], fam, n_samples=4000, seed=4)
    assert res.gri[1] == again.gri[0]  # same seed: same samples, same answer
    assert np.all(res.gci > 0) and np.all(res.gri >= 0)
    path = res.write_csv(tmp_path / "s.csv", ["t", "a2", "d4", "gri", "gri_std_error", "gci"])
    lines = path.read_text().splitlines()
    assert lines[0] == "t,a2,d4,gri,gri_std_error,gci" and len(lines) == 3
    assert float(lines[1].split(",")[1]) == pytest.approx(0.1 / math.sqrt(2))
