"""``pinclear paper 5r|cpm|3r`` on a real ``distributed.LocalCluster``: the same tables, bit for bit.

The cluster is stopped through its own handle in the fixture's ``finally``.
"""

from __future__ import annotations

import argparse
import json
import math
import os

import numpy as np
import pytest

distributed = pytest.importorskip("distributed")

from pinclear.cli import main  # noqa: E402
from pinclear.execution import blas_threads_per_worker, dask_client  # noqa: E402
from pinclear.paper.studies.common import settings_from_args  # noqa: E402
from pinclear.paper.studies.paper_5r import simplex_table  # noqa: E402
from pinclear.paper.studies.paper_cpm import gri_table  # noqa: E402


def _bits(rows) -> list:
    """Every value's exact float bits (NaN compared as NaN)."""
    return [[float(v).hex() if not math.isnan(float(v)) else "nan" for v in r] for r in rows]


def _worker_blas_threads():
    """The worker's own ``OPENBLAS_NUM_THREADS`` (a module function: ``os.environ.get`` as a
    bound method would pickle the client's environment and read that instead)."""
    return os.environ.get("OPENBLAS_NUM_THREADS")


def test_paper_5r_and_cpm_tables_on_two_workers_equal_in_process():
    args = argparse.Namespace(quick=True, samples=2000, seed=3)
    s = settings_from_args(args, quick_samples=2000, samples=2000)
    # two assemblable designs and one that is not (L1 + L2 < L3: reported, not fatal)
    designs = [(0.12, 0.1, 0.08), (0.09, 0.12, 0.09), (0.03, 0.03, 0.24)]
    l1s = [0.05, 0.08, 0.1]
    local_5r, local_skip = simplex_table(s, designs)
    local_cpm = gri_table(s, l1s, 3, 2000)
    seen = []
    with dask_client(workers=2) as client:
        client.wait_for_workers(2, timeout=120)
        remote_5r, remote_skip = simplex_table(
            s, designs, client=client, progress=lambda d, n: seen.append(d)
        )
        remote_cpm = gri_table(s, l1s, 3, 2000, client=client)
        blas = client.run(_worker_blas_threads)
    # each worker got cores // 2 BLAS threads (1 on a 2-core machine), set before it started
    assert sorted(blas.values()) == [str(blas_threads_per_worker(2))] * 2
    assert _bits(remote_5r) == _bits(local_5r) and remote_skip == local_skip
    assert _bits(remote_cpm) == _bits(local_cpm)
    assert sorted(seen) == [1, 2, 3]
    # the tables hold real numbers: the nominal 5R has a positive GRI and points in its MIW
    assert local_5r[0][3] > 0 and local_5r[0][6] > 0
    assert [d["lengths"] for d in local_skip] == [[0.03, 0.03, 0.24]]
    assert all(r[4] >= 0 and 0 < r[6] <= 1 for r in local_cpm)


@pytest.mark.slow
def test_paper_3r_quick_runs_on_two_workers(tmp_path):
    out = tmp_path / "p3r"
    argv = ["paper", "3r", "--out", str(out), "--quick", "--quiet", "--samples", "2000", "--workers", "2"]
    assert main(argv) == 0
    rows = [ln for ln in (out / "gri_vs_t.csv").read_text().splitlines() if not ln.startswith("#")]
    assert len(rows) == 1 + 11  # header + the quick sweep's 11 designs
    gri = np.array([float(r.split(",")[3]) for r in rows[1:]])
    assert np.all((gri >= 0) & (gri <= 1)) and gri.max() > 0
    assert json.loads((out / "summary.json").read_text())
