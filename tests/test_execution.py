"""The execution layer without Dask: chunk plans, seeds, the results store, executors."""

from __future__ import annotations

import concurrent.futures
import json
import os
import shutil
import sys

import numpy as np
import pytest

from pinclear.errors import OutputError, PinclearError
from pinclear.execution import (
    ChunkPlan,
    Execution,
    ExecutionError,
    ResultStore,
    StoreMismatchError,
    chunk_seed,
    dask_client,
    run_chunks,
    run_plan,
    spec_difference,
)


def test_chunk_plan_covers_every_item_once():
    plan = ChunkPlan(103, 10)
    chunks = plan.chunks()
    assert plan.n_chunks == 11 == len(chunks)
    covered = np.concatenate([np.arange(c.start, c.stop) for c in chunks])
    np.testing.assert_array_equal(covered, np.arange(103))
    assert chunks[-1].size == 3


def test_spawned_seeds_are_seedsequence_children():
    children = np.random.SeedSequence(12345).spawn(5)
    for i, child in enumerate(children):
        expected = int(child.generate_state(1, dtype=np.uint64)[0]) >> 1
        assert chunk_seed(12345, i) == expected
        assert ChunkPlan(50, 10, seed=12345, seeds="spawn").chunk(i).seed == expected
    assert {c.seed for c in ChunkPlan(50, 10, seed=7).chunks()} == {7}  # common random numbers


def _square(x):
    return {"y": np.array([x * x])}, {"x": x}


def test_run_chunks_any_order_same_outputs():
    payloads = {i: i for i in range(9)}
    seen = {}
    run_chunks(_square, payloads, lambda i, out: seen.setdefault(i, out))
    with concurrent.futures.ThreadPoolExecutor(3) as ex:
        out = run_plan(_square, lambda c: c.index, ChunkPlan(9, 1), executor=ex)
    assert [int(a["y"][0]) for a, _ in out.outputs] == [i * i for i in range(9)]
    assert out.computed == 9 and out.resumed == 0
    assert sorted(seen) == list(range(9))


def test_store_round_trip_is_exact_and_resumes(tmp_path):
    spec = {"method": "mc", "seed": 0}
    store = ResultStore.open(tmp_path / "s", spec, 3)
    a = {"p": np.array([0.1, 1 / 3, np.pi]), "k": np.arange(4)}
    store.write(1, a, {"v": 1 / 7, "t": (1, 2)})
    arrays, record = store.read(1)
    assert arrays["p"].tobytes() == a["p"].tobytes() and record == {"v": 1 / 7, "t": [1, 2]}
    again = ResultStore.open(tmp_path / "s", spec, 3)
    assert again.done() == {1}
    calls = []

    def payload(c):
        calls.append(c.index)
        return c.index

    out = run_plan(_square, payload, ChunkPlan(3, 1), store=again)
    assert calls == [0, 2] and out.resumed == 1 and out.computed == 2
    assert ResultStore.open(tmp_path / "s", spec, 3).done() == {0, 1, 2}
    kept = (".npz", ".sha256")  # chunks and their checksums, no temporaries
    assert not [p for p in (tmp_path / "s" / "chunks").iterdir() if p.suffix not in kept]


def test_changed_spec_is_refused_naming_the_difference(tmp_path):
    ResultStore.open(tmp_path, {"method": "mc", "region": {"n": [3, 8]}}, 2)
    with pytest.raises(StoreMismatchError, match=r"region\.n is \[3, 8\] there but \[3, 9\] here"):
        ResultStore.open(tmp_path, {"method": "mc", "region": {"n": [3, 9]}}, 2)
    assert spec_difference({"a": 1.0}, {"a": 1.0}) is None


def test_failed_write_leaves_no_chunk(tmp_path, monkeypatch):
    store = ResultStore.open(tmp_path, {"x": 1}, 2)

    def full_disk(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(np, "savez", full_disk)
    with pytest.raises(OutputError, match="No space left"):
        store.write(0, {"a": np.zeros(3)}, {})
    assert store.done() == set()
    assert list((tmp_path / "chunks").iterdir()) == []


def test_not_enough_free_space_is_refused_before_work(tmp_path, monkeypatch):
    monkeypatch.setattr(shutil, "disk_usage", lambda p: shutil._ntuple_diskusage(10**9, 10**9 - 100, 100))
    with pytest.raises(OutputError, match="MB free"):
        ResultStore.open(tmp_path, {"x": 1}, 10, bytes_per_chunk=1000)


@pytest.mark.skipif(os.geteuid() == 0 if hasattr(os, "geteuid") else True, reason="root writes anywhere")
def test_unwritable_store_is_refused(tmp_path):
    tmp_path.chmod(0o500)
    try:
        with pytest.raises(OutputError, match="cannot"):
            ResultStore.open(tmp_path / "s", {"x": 1}, 1)
    finally:
        tmp_path.chmod(0o700)


def test_store_under_a_file_is_refused(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(OutputError, match="cannot create the results store"):
        ResultStore.open(tmp_path / "f" / "s", {"x": 1}, 1)


def test_gri_chunks_on_a_process_pool_equal_one_piece():
    from pinclear.paper.family import paper_3r_family
    from pinclear.workspace.indices import workspace_gri

    mech, region, _ = paper_3r_family(region_n=(2, 3, 4))(0.12)
    whole = workspace_gri(mech, region, n_samples=4000, seed=3)
    with concurrent.futures.ProcessPoolExecutor(2) as ex:
        parts = workspace_gri(
            mech, region, n_samples=4000, seed=3, execution=Execution(executor=ex, chunk_size=5)
        )
    assert parts.details["n_chunks"] == 5
    assert parts.gri == whole.gri and parts.std_error == whole.std_error
    np.testing.assert_array_equal(parts.p_f, whole.p_f)


def test_sweep_resumes_from_its_store(tmp_path):
    from pinclear.design import sweep
    from pinclear.paper.family import paper_3r_family

    fam = paper_3r_family(region_n=(2, 2, 3))
    ts = [0.08, 0.2]
    ref = sweep("t", ts, fam, n_samples=3000)
    first = sweep("t", ts, fam, n_samples=3000, execution=Execution(store=tmp_path))
    (tmp_path / "chunks" / "000001.npz").unlink()  # as if interrupted before design 1 finished
    resumed = sweep("t", ts, fam, n_samples=3000, execution=Execution(store=str(tmp_path)))
    assert first.details["chunks_computed"] == 2
    assert resumed.details == {"n_chunks": 2, "chunks_computed": 1, "chunks_resumed": 1}
    np.testing.assert_array_equal(resumed.gri, ref.gri)
    np.testing.assert_array_equal(resumed.gri_std_error, ref.gri_std_error)
    np.testing.assert_array_equal(resumed.gci, ref.gci)
    with pytest.raises(StoreMismatchError, match="n_samples is 3000 there but 3001 here"):
        sweep("t", ts, fam, n_samples=3001, execution=Execution(store=tmp_path))
    spec = json.loads((tmp_path / "store.json").read_text())
    assert spec["designs"][0]["clearance"] and spec["pinclear_version"]


def test_missing_dask_says_how_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(ExecutionError, match=r'pip install "pinclear\[dask\]"'), dask_client(workers=1):
        pass


def test_cli_unwritable_out_fails_before_work(tmp_path, capsys):
    from pinclear.cli import main

    (tmp_path / "f").write_text("x")
    code = main(
        ["gri", "paper_3r", "--paper-torus", "0.1,0.15", "--n", "2,2,2", "--out", str(tmp_path / "f")]
    )
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "is a file" in err


def test_blas_threads_per_worker_share_the_cores():
    from pinclear.execution import blas_threads_per_worker

    assert [blas_threads_per_worker(w, cores=2) for w in (1, 2, 3)] == [2, 1, 1]
    assert [blas_threads_per_worker(w, cores=16) for w in (1, 3, 16)] == [16, 5, 1]
    with pytest.raises(PinclearError):
        blas_threads_per_worker(0, cores=2)
