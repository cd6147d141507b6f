"""Region sensitivities, allocation and design optimisation on a real ``LocalCluster``.

Each answer on the cluster must equal the in-process one bit for bit (same seed, same
chunking). Truths that do not come from the code under test: the pooled moments of two
identical chunks (closed form), a chunked Monte Carlo estimate against the unchunked
one within their standard errors, and the page faults a worker takes per large
temporary array (counted by the kernel, ``getrusage``). The cluster is stopped in the
fixture's ``finally``.
"""

from __future__ import annotations

import json
import math
import sys
import time

import numpy as np
import pytest

distributed = pytest.importorskip("distributed")

from pinclear.cli import main  # noqa: E402
from pinclear.decisions import region_sensitivity  # noqa: E402
from pinclear.decisions.allocate import allocate  # noqa: E402
from pinclear.decisions.optimize import optimize  # noqa: E402
from pinclear.decisions.sensitivity import _pooled  # noqa: E402
from pinclear.errors import InvalidParameterError  # noqa: E402
from pinclear.execution import Execution  # noqa: E402
from pinclear.mechanisms import load_mechanism  # noqa: E402
from pinclear.paper.family import paper_3r_family  # noqa: E402
from pinclear.reliability.sensitivity import mc_sensitivities  # noqa: E402

STUDY = {
    "e_max": 1e-3,
    "seed": 0,
    "samples": 64,
    "verify_samples": 32,
    "sweep_samples": 2000,
    "design": {
        "family": "paper_3r",
        "objective": "gri",
        "region_n": [2, 3, 4],
        "variables": {"t": {"bounds": [0.05, 0.3]}},
    },
}
# the workers cannot import this test module: send its functions by value
pytest.importorskip("cloudpickle").register_pickle_by_value(sys.modules[__name__])

POSES = [[0.3, -1.0, -1.2], [0.0, -0.6, -1.8], [-0.5, -1.3, -0.9]]


def _no_seconds(d: dict) -> dict:
    return {k: v for k, v in d.items() if k != "seconds"}


def _region():
    mech, region, _ = paper_3r_family(region_n=(2, 3, 4))(0.1)
    return mech, region


@pytest.mark.parametrize("method, n, size", [("mc", 12_000, 5_000), ("exact", 64, 5)])
def test_region_sensitivity_on_cluster_equals_in_process(client, method, n, size):
    mech, region = _region()
    local = region_sensitivity(
        mech, region, method=method, n_samples=n, seed=4, execution=Execution(chunk_size=size)
    )
    remote = region_sensitivity(
        mech, region, method=method, n_samples=n, seed=4, execution=Execution(chunk_size=size, client=client)
    )
    assert _no_seconds(remote.to_dict()) == _no_seconds(local.to_dict())
    if method == "exact":  # pose i keeps its seed: chunking changes nothing
        whole = region_sensitivity(mech, region, method=method, n_samples=n, seed=4)
        assert _no_seconds(whole.to_dict()) == _no_seconds(local.to_dict())


def test_pooled_moments_closed_form():
    ls = load_mechanism("paper_3r").limit_state_at(np.array([0.3, -1.0, -1.2]))
    one = mc_sensitivities(ls, n_samples=4000, seed=1)
    two = _pooled([one, one], time.perf_counter())
    # the same 4000 samples twice: the same mean, the variance over 8000 samples
    shrink = math.sqrt(3999 / 7999)
    assert two.n_samples == 8000 and two.p_f == pytest.approx(one.p_f, rel=1e-14)
    assert two.std_error == pytest.approx(one.std_error * shrink, rel=1e-10)
    np.testing.assert_allclose(two.dscale_se, one.dscale_se * shrink, rtol=1e-10)
    np.testing.assert_allclose(two.dmean, one.dmean, rtol=1e-12)


def test_chunked_mc_sensitivity_agrees_with_one_stream():
    mech, region = _region()
    whole = region_sensitivity(mech, region, n_samples=40_000, seed=3)
    parts = region_sensitivity(mech, region, n_samples=40_000, seed=3, execution=Execution(chunk_size=10_000))
    assert parts.details["chunks"] == 4 and parts.n_samples == 40_000
    # independent streams: the difference is within 4 combined standard errors
    assert abs(parts.p_f - whole.p_f) < 4 * math.hypot(parts.std_error, whole.std_error)
    for a, b in zip(parts.joints, whole.joints, strict=True):
        assert abs(a.elasticity - b.elasticity) < 4 * math.hypot(
            a.elasticity_std_error, b.elasticity_std_error
        )


def test_allocate_on_cluster_equals_in_process(client):
    mech = load_mechanism("paper_3r")
    kw = dict(target_pf=0.01, n_samples=256, seed=2, verify_cov=0.3)
    local = allocate(mech, POSES, **kw)
    remote = allocate(mech, POSES, execution=Execution(chunk_size=2, client=client), **kw)
    assert _no_seconds(remote.to_dict()) == _no_seconds(local.to_dict())
    assert remote.n_evaluations == local.n_evaluations > 3


def test_optimize_on_cluster_equals_in_process(client):
    local = optimize(STUDY, sweep_values=4)
    remote = optimize(STUDY, sweep_values=4, execution=Execution(chunk_size=8, client=client))
    a, b = local.to_dict(), remote.to_dict()
    for d in (a, b):
        d.pop("seconds")
        d["sweep"].pop("seconds")
    assert a == b


def test_cli_runs_on_a_scheduler(client, capsys, tmp_path):
    addr = client.scheduler.address
    region = ["--paper-torus", "0.15,0.10", "--n", "2,3,4", "--e-max", "5e-4"]
    mech_args = ["paper_3r", *region, "--samples", "4000", "--json", "--yes"]
    outs = []
    for extra in ([], ["--scheduler", addr, "--quiet"]):
        assert main(["sensitivity", *mech_args, *extra]) == 0
        outs.append(_no_seconds(json.loads(capsys.readouterr().out)))
    assert outs[0]["n_samples"] == outs[1]["n_samples"] == 4000 and outs[0]["p_f"] > 0.01
    # in-process one stream, on the scheduler chunks with their own seeds: close, not equal
    assert abs(outs[0]["p_f"] - outs[1]["p_f"]) < 4 * math.hypot(outs[0]["std_error"], outs[1]["std_error"])
    study = tmp_path / "s.toml"
    study.write_text(
        'e_max = 1e-3\nseed = 0\nsamples = 64\nverify_samples = 32\n[design]\nfamily = "paper_3r"\n'
        "region_n = [2, 3, 4]\n[design.variables.t]\nbounds = [0.05, 0.3]\n",
        encoding="utf-8",
    )
    got = []
    for extra in ([], ["--scheduler", addr]):
        assert main(["optimize", str(study), "--no-sweep", "--json", *extra]) == 0
        got.append(_no_seconds(json.loads(capsys.readouterr().out)))
    assert got[0] == got[1]
    q = ["--q", "0.3,-1.0,-1.2", "--q", "0.0,-0.6,-1.8", "--allow-outside-limits"]  # joint3 -1.8 < -1.571
    got = []
    for k, extra in enumerate(([], ["--scheduler", addr])):
        argv = ["allocate", "paper_3r", *q, "--target-pf", "0.01", "--samples", "128", "--json"]
        assert main([*argv, "--out", str(tmp_path / f"a{k}"), *extra]) == 0
        out = _no_seconds(json.loads(capsys.readouterr().out))
        out.pop("files")
        got.append(out)
    assert got[0] == got[1]


def test_one_pose_sensitivity_refuses_workers(capsys):
    assert main(["sensitivity", "paper_3r", "--q", "0.3,-1.0,-1.2", "--workers", "2", "--yes"]) == 2
    assert "one pose (--q) runs in-process" in capsys.readouterr().err


def test_region_sensitivity_takes_where_it_runs_only_as_an_execution(tmp_path):
    mech, region = _region()
    with pytest.raises(TypeError, match="chunk_size"):
        region_sensitivity(mech, region, n_samples=1000, chunk_size=500)  # type: ignore[call-arg]
    with pytest.raises(InvalidParameterError, match="does not use execution.store"):
        region_sensitivity(mech, region, n_samples=1000, execution=Execution(store=tmp_path))
    with pytest.raises(InvalidParameterError, match="pinclear.execution.Execution"):
        region_sensitivity(mech, region, n_samples=1000, execution={"chunk_size": 500})  # type: ignore[arg-type]


def test_chunked_sensitivity_needs_a_seed():
    mech, region = _region()
    with pytest.raises(InvalidParameterError, match="seed"):
        region_sensitivity(mech, region, n_samples=1000, seed=None, execution=Execution(chunk_size=500))


def _faults_of_large_temporaries(n: int = 20) -> tuple[bool, int]:
    """Minor page faults of ``n`` allocate-fill-free cycles of a 12 MB array, after a first chunk."""
    import resource

    from pinclear.execution import executors

    tuned = bool(executors._MALLOC_TUNED and executors._MALLOC_TUNED[0])
    np.ones(3 * 2**20, dtype=np.float32)  # warm the heap
    f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(n):
        a = np.empty(3 * 2**20, dtype=np.float32)  # 12 MB, like one block's product
        a.fill(1.0)
        del a
    return tuned, resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0


def _chunk(payload):
    return _faults_of_large_temporaries()


def test_worker_reuses_heap_for_large_temporaries(client):
    """Dask's nanny sets MALLOC_TRIM_THRESHOLD_, which makes every 12 MB temporary a fresh
    mmap (3072 page faults each); after a pinclear chunk the worker reuses its heap."""
    from pinclear.execution import run_chunks

    env = client.run(lambda: __import__("os").environ.get("MALLOC_TRIM_THRESHOLD_"))
    assert set(env.values()) == {"65536"}  # the nanny's setting, which the tuning undoes
    out: dict = {}
    run_chunks(_chunk, {0: None, 1: None}, out.__setitem__, client=client)
    pages = 3 * 2**20 * 4 // 4096
    for tuned, faults in out.values():
        assert tuned
        assert faults < 2 * pages  # not 20 x 3072: the pages are faulted in once at most


def test_local_cluster_leaves_this_process_environment_alone(monkeypatch):
    """A nanny writes MALLOC_TRIM_THRESHOLD_ and the BLAS thread counts into the client's
    os.environ before spawning; dask_client puts the environment back."""
    import os

    from pinclear.execution import dask_client

    for key in ("MALLOC_TRIM_THRESHOLD_", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        monkeypatch.delenv(key, raising=False)
    before = dict(os.environ)
    with dask_client(workers=1, blas_threads=1) as c:
        env = c.run(lambda: __import__("os").environ.get("OMP_NUM_THREADS"))
        assert set(env.values()) == {"1"}  # the worker got it
        assert "MALLOC_TRIM_THRESHOLD_" not in os.environ
    assert dict(os.environ) == before


def test_allocate_on_an_executor_equals_in_process():
    from concurrent.futures import ThreadPoolExecutor

    mech = load_mechanism("paper_3r")
    kw = dict(target_pf=0.02, n_samples=128, seed=5, verify_cov=0.3)
    local = allocate(mech, POSES[:2], **kw)
    with ThreadPoolExecutor(2) as pool:
        remote = allocate(mech, POSES[:2], execution=Execution(executor=pool), **kw)
    assert _no_seconds(remote.to_dict()) == _no_seconds(local.to_dict())
