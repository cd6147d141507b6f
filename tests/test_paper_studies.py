"""``pinclear paper``: options recorded in every output, the figure style, the 5R simplex."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

from pinclear.cli import main
from pinclear.paper.studies.common import read_csv, settings_from_args
from pinclear.paper.studies.paper_5r import STEP, TOTAL, simplex_designs
from pinclear.plots.style import FigureMeta, caption_text, pf_scale


def test_simplex_has_60_designs_with_its_edges():
    designs = simplex_designs(STEP)
    arr = np.array(designs)
    # at least 60 designs that can be assembled (L1 + L2 > L3 under the reading L3 = |O A_i|)
    assert np.sum(arr[:, 0] + arr[:, 1] > arr[:, 2] + 1e-9) >= 60
    assert np.allclose(arr.sum(axis=1), TOTAL)
    # the grid reaches each edge of the simplex (a length at its minimum) and its corners
    for k in range(3):
        assert np.isclose(arr[:, k].min(), STEP, atol=1e-6)
        assert np.isclose(arr[:, k].max(), TOTAL - 2 * STEP, atol=1e-6)
    assert len({tuple(d) for d in designs}) == len(designs)


def test_settings_from_args_reads_every_option(tmp_path):
    args = argparse.Namespace(
        cov=0.2, e_max=5e-4, rule="paper", model="linear", sigma_q=1e-5, clearances=None
    )
    s = settings_from_args(args, quick_samples=10, samples=20)
    assert s.cov == 0.2 and s.e_max == 5e-4 and s.rule == "paper" and s.clearance.sigma_q == 1e-5
    rec = s.record()
    assert rec["clearance_spec"] == s.clearance.to_dict() and rec["samples"] == 20
    text = caption_text(s.meta("paper_5r"))
    for part in ("paper_5r", "method mc", "20 samples/pose", "e_max = 0.5 mm", "cov = 0.2", "rule paper"):
        assert part in text


@pytest.mark.parametrize(
    "bad",
    [["--cov=-1"], ["--e-max", "0"], ["--sigma-q=-1e-3"], ["--model", "nonlinear", "--method", "exact"]],
)
def test_paper_refuses_bad_options(bad, tmp_path, capsys):
    assert main(["paper", "cpm", "--out", str(tmp_path), "--quick", "--quiet", *bad]) == 2
    assert "error" in capsys.readouterr().err.lower()


def test_pf_scale_tells_zero_from_below_the_floor():
    meta = FigureMeta(robot="r", method="mc", samples=1000, e_max=1e-3, cov=1 / 3)
    s = pf_scale([0.0, 0.002, 0.05], meta)
    assert s.floor == pytest.approx(1e-3) and "no failure in 1000 samples" in s.zero_label
    exact = pf_scale(
        [1e-14, 1e-3, 0.1], FigureMeta(robot="r", method="exact", samples=None, e_max=1e-3, cov=0.3)
    )
    # a non-sampling method: floor at most 8 decades below the top, 1e-14 is below it
    assert exact.floor == pytest.approx(1e-9) and 1e-14 < exact.floor


@pytest.mark.slow
def test_cpm_quick_records_options_in_every_output(tmp_path):
    argv = ["paper", "cpm", "--out", str(tmp_path), "--quick", "--quiet", "--samples", "1000"]
    assert main([*argv, "--cov", "0.25", "--e-max", "8e-4"]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["settings"]["cov"] == 0.25 and summary["settings"]["e_max"] == 8e-4
    assert summary["settings"]["clearance_spec"]["default"]["cov"] == 0.25
    for name in ("plane_z008.csv", "fig14b_gri.csv"):
        head = [ln for ln in (tmp_path / name).read_text().splitlines() if ln.startswith("#")]
        assert "# cov: 0.25" in head and "# e_max: 0.0008" in head and "# method: mc" in head
        assert read_csv(tmp_path / name)
