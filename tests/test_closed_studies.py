"""The paper's parallel-mechanism studies run end to end (quick mode)."""

from __future__ import annotations

import argparse
import csv
import json

import numpy as np
import pytest


@pytest.mark.slow
@pytest.mark.parametrize("study", ["paper_5r", "paper_cpm"])
def test_quick_study_writes_results(study, tmp_path):
    import importlib

    mod = importlib.import_module(f"pinclear.paper.studies.{study}")
    args = argparse.Namespace(samples=2000, seed=0, method=None, quick=True, quiet=True)
    assert mod.run(tmp_path, args) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    if study == "paper_5r":
        lines = (tmp_path / "workspace.csv").read_text().splitlines()
        rows = list(csv.DictReader(ln for ln in lines if not ln.startswith("#")))
        usable = [r for r in rows if r["usable"] == "1"]
        pf = np.array([float(r["pf_closure"]) for r in usable])
        t2 = np.array([float(r["type2"]) for r in usable])
        # p_f rises towards the type II locus (paper Fig. 11)
        assert pf[t2 < np.quantile(t2, 0.1)].mean() > 10 * pf[t2 > np.quantile(t2, 0.5)].mean()
        assert (tmp_path / "fig12_simplex.png").is_file()
    else:
        # the CPM's GCI is 1 everywhere (J = I)
        assert summary["gci_plane_min"] == pytest.approx(1.0, abs=1e-9)
        assert all(v == pytest.approx(1.0, abs=1e-9) for v in summary["gci_by_l1"].values())
        assert (tmp_path / "fig14b_gri.png").is_file()
