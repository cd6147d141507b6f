"""Chunks on a real ``distributed.LocalCluster`` (worker processes): same answers, faults survived.

Every process started here is stopped through its own handle (the cluster in the
fixture's ``finally``, the CLI subprocess by ``Popen.kill``); timeouts are generous for a
loaded 2-core machine.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

distributed = pytest.importorskip("distributed")

from pinclear.design import sweep  # noqa: E402
from pinclear.execution import Execution  # noqa: E402
from pinclear.mechanisms import load_mechanism  # noqa: E402
from pinclear.paper.family import paper_3r_family  # noqa: E402
from pinclear.paper.torus import paper_3r_torus  # noqa: E402
from pinclear.workspace.indices import workspace_gri  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _same(a, b):
    assert a.gri == b.gri and a.std_error == b.std_error and a.gci == b.gci
    np.testing.assert_array_equal(a.p_f, b.p_f)
    np.testing.assert_array_equal(a.p_f_std_error, b.p_f_std_error)


def test_gri_on_cluster_equals_in_process(client):
    mech, region, _ = paper_3r_family(region_n=(2, 4, 6))(0.1)
    whole = workspace_gri(mech, region, n_samples=20_000, seed=5)
    parts = workspace_gri(
        mech, region, n_samples=20_000, seed=5, execution=Execution(chunk_size=7, client=client)
    )
    assert parts.details["n_chunks"] == 7
    _same(parts, whole)


def test_sweep_on_cluster_equals_in_process(client, tmp_path):
    fam = paper_3r_family(region_n=(2, 3, 4))
    ts = [0.06, 0.15, 0.28]
    local = sweep("t", ts, fam, n_samples=10_000, seed=1)
    remote = sweep("t", ts, fam, n_samples=10_000, seed=1, execution=Execution(client=client, store=tmp_path))
    for a, b in zip(local.results, remote.results, strict=True):
        _same(a, b)
        assert a.warnings == b.warnings


def test_worker_killed_mid_run_same_result(client):
    mech, region, _ = paper_3r_family(region_n=(2, 3, 4))(0.1)
    kw = dict(n_samples=20_000, seed=2, batched=False)  # pose by pose: 24 chunks of real work
    reference = workspace_gri(mech, region, **kw)
    started = threading.Event()
    done = []
    box = {}

    def progress(k, total):
        done.append(k)
        if k >= 2:
            started.set()

    def work():
        try:
            chunks = Execution(chunk_size=1, client=client)
            box["result"] = workspace_gri(mech, region, progress=progress, execution=chunks, **kw)
        except BaseException as exc:  # handed to the test thread
            box["error"] = exc

    thread = threading.Thread(target=work)
    thread.start()
    assert started.wait(180), "no chunk finished within 180 s"
    pids = client.run(os.getpid)
    victim = max(pids.values())
    os.kill(victim, signal.SIGKILL)
    at_kill = done[-1]
    thread.join(300)
    assert not thread.is_alive()
    assert "error" not in box, box.get("error")
    assert at_kill < 24, "the run finished before the kill; nothing was tested"
    assert victim not in client.run(os.getpid).values()
    _same(box["result"], reference)


def _gri_cli(out: Path, *extra: str) -> list[str]:
    return [
        sys.executable,
        "-m",
        "pinclear",
        "gri",
        "paper_3r",
        "--paper-torus",
        "0.1,0.15",
        "--n",
        "2,2,3",
        "--method",
        "exact",
        "--samples",
        "4000",
        "--chunk-size",
        "1",
        "--out",
        str(out),
        "--quiet",
        "--json",
        "--arrays",
        *extra,
    ]


def test_killed_client_resumes_recomputing_only_missing_chunks(client, tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    out = tmp_path / "res"
    chunks = tmp_path / "res.partial" / "gri" / "chunks"  # the unfinished run's store
    proc = subprocess.Popen(_gri_cli(out), env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and proc.poll() is None:
            if chunks.is_dir() and len(list(chunks.glob("[0-9]*.npz"))) >= 3:
                break
            time.sleep(0.02)
        assert proc.poll() is None, proc.stderr.read().decode()
    finally:
        proc.kill()
        proc.wait(60)
    # finished chunks only: a chunk being written when the client died is a hidden
    # ".000007.xxxx.tmp.npz" (pathlib's "*" matches it), removed by the rerun
    stored = len(list(chunks.glob("[0-9]*.npz")))
    assert 3 <= stored < 12
    for p in chunks.glob("[0-9]*.npz"):  # every stored chunk is whole
        with np.load(p) as npz:
            assert npz["a_p_f"].shape == (1,)
    rerun = subprocess.run(
        _gri_cli(out, "--scheduler", client.scheduler.address),
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert rerun.returncode == 0, rerun.stderr
    doc = json.loads(rerun.stdout)
    assert doc["details"]["chunks_resumed"] == stored
    assert doc["details"]["chunks_computed"] == 12 - stored
    chunks = out / "store" / "gri" / "chunks"  # the complete result's store
    assert sorted(p.name for p in chunks.glob("*.npz")) == [f"{i:06d}.npz" for i in range(12)]
    assert not (tmp_path / "res.partial").exists()
    mech = load_mechanism("paper_3r")
    region = paper_3r_torus(0.1, 0.15, n=(2, 2, 3))
    reference = workspace_gri(mech, region, method="exact", n_samples=4000, seed=0)
    assert doc["gri"] == reference.gri
    np.testing.assert_array_equal(np.array(doc["p_f"]), reference.p_f)


def test_changed_spec_refused_on_cluster(client, tmp_path):
    from pinclear.execution import StoreMismatchError

    mech, region, _ = paper_3r_family(region_n=(2, 2, 2))(0.1)
    chunks = Execution(client=client, store=tmp_path, chunk_size=4)
    workspace_gri(mech, region, n_samples=2000, execution=chunks)
    other, region2, _ = paper_3r_family(region_n=(2, 2, 2), e_max=2e-3)(0.1)
    with pytest.raises(StoreMismatchError, match="e_max is 0.001 there but 0.002 here"):
        workspace_gri(other, region2, n_samples=2000, execution=chunks)


def test_sweep_cli_on_cluster_writes_the_store_an_in_process_rerun_rebuilds_from(client, tmp_path, capsys):
    """``sweep --out --scheduler``: the same staged store as in-process (tests/test_sweep_store.py);
    the same command in-process rebuilds it computing nothing, and the CSV is the in-process one."""
    from pinclear.cli import main

    study = tmp_path / "s.toml"
    study.write_text("samples = 4000\nseed = 1\n[sweep]\nvalues = [0.06, 0.15, 0.28]\nregion_n = [1, 2, 3]\n")
    remote, local = tmp_path / "remote", tmp_path / "local"
    addr = client.scheduler.address
    assert main(["sweep", str(study), "--out", str(remote), "--quiet", "--scheduler", addr]) == 0
    assert main(["sweep", str(study), "--out", str(local), "--quiet"]) == 0
    assert (remote / "sweep.csv").read_bytes() == (local / "sweep.csv").read_bytes()
    stored = [
        sorted(p.relative_to(d / "store").as_posix() for p in (d / "store").rglob("*"))
        for d in (remote, local)
    ]
    assert stored[0] == stored[1] and "sweep/chunks/000002.npz" in stored[0]
    spec = "store/sweep/store.json"
    assert (remote / spec).read_bytes() == (local / spec).read_bytes()
    assert not (tmp_path / "remote.partial").exists()
    capsys.readouterr()
    assert main(["sweep", str(study), "--out", str(remote)]) == 0
    assert "rebuilt from its results store: 0 chunks computed, 3 read" in capsys.readouterr().err
    assert (remote / "sweep.csv").read_bytes() == (local / "sweep.csv").read_bytes()
