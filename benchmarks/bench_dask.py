"""The Fig. 8 sweep in-process vs on Dask: speed-up and per-chunk overhead.

The paper's 3R family (:func:`pinclear.paper.family.paper_3r_family`, torus part of
Eq. 18 with ``region_n`` points, ``a2 + d4 = 0.25 m``) is swept over ``--designs``
values of ``t`` at ``--samples`` samples per pose (default 1e6), one design per chunk:

1. in-process with the BLAS's default threads (this process: the float32 products of
   the batched Monte Carlo kernel already use every core through a multi-threaded BLAS);
2. in-process with BLAS pinned to one thread (a subprocess with ``OMP_NUM_THREADS``,
   ``OPENBLAS_NUM_THREADS``, ``MKL_NUM_THREADS`` = 1): the baseline of the speed-up goal,
   since a Dask worker runs one thread;
3. on a 2-worker ``LocalCluster`` (what ``--workers 2`` starts: one task thread and
   ``cores // 2`` BLAS threads per worker);
4. through ``--scheduler``: a separately started ``dask scheduler`` and two
   ``dask worker`` processes (``--nthreads 1``), stopped afterwards by their handles;
5. (``--one-worker``) a 1-worker ``LocalCluster`` with 1 and with ``cores`` BLAS threads:
   whether a worker should keep the idle cores' BLAS threads;
6. the compute cost of one chunk (``--cost-designs`` designs, the first of each process
   left out as warm-up): the chunk's own CPU time (``time.thread_time``) and minor page
   faults (``getrusage``), in-process on one BLAS thread (alone, and two such processes
   side by side: what two workers on two cores share), on a 2-worker ``LocalCluster``
   through pinclear (``run_chunks``) and on the same cluster submitted raw (the nanny's
   ``MALLOC_TRIM_THRESHOLD_=65536`` left in force, i.e. before
   :func:`pinclear.execution.tune_worker_malloc`). CPU time per chunk is a ratio load
   affects less than wall time (``--cost-only`` runs just this part);
7. (``--searches``, alone) ``allocate`` over 48 poses and a Monte Carlo region
   sensitivity of one Fig. 8 design (384 poses x 1e6 samples), in-process vs
   ``--workers 2``, each checked identical to its in-process run (same chunking).

Speed-ups are printed against both in-process runs, measured in the same run. Per-chunk
overhead = ``(wall x workers - sum of the chunks' own compute time) / chunks``, as a
fraction of the mean chunk compute time (timed on the worker, inside ``workspace_gri``).
Every Dask result is checked equal, bit for bit, to the in-process one. Run::

    PYTHONPATH=. python benchmarks/bench_dask.py [--designs 35] [--samples 1e6] [--region-n 3,8,16]
    PYTHONPATH=. python benchmarks/bench_dask.py --cost-only [--cost-designs 7]

Timings on a machine loaded by other work are noisy: read the ratios, not the seconds.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import time

import numpy as np

from pinclear.design import sweep
from pinclear.execution import dask_client
from pinclear.paper.family import PAPER_3R_TOTAL, paper_3r_family


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


BLAS_ONE = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def _one_thread_env() -> dict:
    """This environment with BLAS on one thread and no malloc settings (a nanny's leftovers)."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("MALLOC_")}
    return {**env, **BLAS_ONE}


def _sweep(ts, fam, samples, **kw):
    """The sweep in-process, or with ``kw`` (``client=``) as its :class:`Execution`."""
    from pinclear.execution import Execution

    t0 = time.perf_counter()
    res = sweep("t", ts, fam, n_samples=samples, seed=0, execution=Execution(**kw) if kw else None)
    wall = time.perf_counter() - t0
    return res, wall, float(sum(r.seconds for r in res.results))


def _report(label, wall, compute, n, baselines, workers=None, same=None):
    chunk = compute / n
    text = f"{label:<34} wall {wall:7.2f} s  chunk {chunk:5.2f} s"
    for name, base in baselines.items():
        text += f"  x{base / wall:4.2f} vs {name}"
    if workers is not None:
        overhead = (wall * workers - compute) / n
        text += f"  overhead/chunk {overhead:6.3f} s ({100 * overhead / chunk:4.1f}%)"
    if same is not None:
        text += f"  identical: {same}"
    print(text, flush=True)


def _same(res, base) -> bool:
    return all(
        a.gri == b.gri and a.std_error == b.std_error and np.array_equal(a.p_f, b.p_f)
        for a, b in zip(res.results, base.results, strict=True)
    )


def _one_thread_in_process(argv) -> tuple[float, float]:
    """Wall and compute seconds of the in-process sweep with BLAS pinned to one thread."""
    env = _one_thread_env()
    out = subprocess.run(
        [sys.executable, __file__, *argv, "--in-process-only"], env=env, capture_output=True, text=True
    )
    if out.returncode != 0:
        raise SystemExit(f"one-thread in-process run failed: {out.stderr.strip().splitlines()[-1:]}")
    rec = json.loads(out.stdout.strip().splitlines()[-1])
    return rec["wall"], rec["compute"]


def _scheduler_processes(env):
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    bindir = os.path.dirname(sys.executable)
    sched = subprocess.Popen(
        [os.path.join(bindir, "dask"), "scheduler", "--port", str(port), "--no-dashboard"],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    workers = [
        subprocess.Popen(
            [os.path.join(bindir, "dask"), "worker", addr, "--nthreads", "1", "--no-dashboard"],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        for _ in range(2)
    ]
    return addr, sched, workers


def _timed_chunk(payload):
    """One design chunk, timed where it runs: ``(CPU seconds of this thread, minor page faults,
    chunks this process ran before)``."""
    import resource

    import pinclear
    from pinclear.design.sweep import _design_chunk

    before = getattr(pinclear, "_bench_chunks", 0)  # process-global, whatever pickled this function
    pinclear._bench_chunks = before + 1
    f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    t0 = time.thread_time()
    _design_chunk(payload)
    return time.thread_time() - t0, resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0, before


def _cost_payloads(ts, fam, samples):
    from pinclear.design.sweep import _DesignTask

    task = _DesignTask(fam, "mc", samples, 0, "error", {})
    return {i: (task, float(t)) for i, t in enumerate(ts)}


def _cost_summary(label, outs) -> float:
    """Mean CPU seconds and faults per chunk, leaving out each process's first chunk."""
    rows = [r for r in outs.values() if r[2] > 0]
    cpu = float(np.mean([r[0] for r in rows]))
    faults = float(np.mean([r[1] for r in rows]))
    print(f"  {label:<46} CPU {cpu:5.2f} s/chunk  {faults:9.0f} page faults/chunk", flush=True)
    return cpu


def _in_process_cost(argv, copies: int = 1) -> dict:
    """Chunk costs of ``copies`` one-thread in-process runs side by side (all their chunks)."""
    env = _one_thread_env()
    cmd = [sys.executable, __file__, *argv, "--cost-in-process"]
    procs = [subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)]
    procs += [
        subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for _ in range(copies - 1)
    ]
    outs = {}
    for k, proc in enumerate(procs):
        stdout, stderr = proc.communicate()
        if proc.returncode != 0:
            raise SystemExit(f"in-process chunk-cost run failed: {stderr.strip().splitlines()[-1:]}")
        rows = json.loads(stdout.strip().splitlines()[-1])
        outs.update({(k, int(i)): v for i, v in rows.items()})
    return outs


def _chunk_costs(ts, fam, samples, sub_argv) -> None:
    """Section 6: what one chunk costs in-process (1 BLAS thread) and on a worker."""
    from pinclear.execution import run_chunks

    payloads = _cost_payloads(ts, fam, samples)
    print(f"chunk compute cost ({len(ts)} designs; each process's first chunk left out):", flush=True)
    base = _cost_summary("in-process, 1 BLAS thread", _in_process_cost(sub_argv))
    pair = _cost_summary("2 in-process runs side by side, 1 thread each", _in_process_cost(sub_argv, 2))
    with dask_client(workers=2) as client:
        client.wait_for_workers(2, timeout=120)
        futs = {i: client.submit(_timed_chunk, p, pure=False) for i, p in payloads.items()}
        raw_outs = {i: f.result() for i, f in futs.items()}  # raw submit: the nanny's malloc settings
        raw = _cost_summary("2 workers, raw client.submit (nanny's malloc)", raw_outs)
    with dask_client(workers=2) as client:
        client.wait_for_workers(2, timeout=120)
        outs: dict = {}
        run_chunks(_timed_chunk, payloads, outs.__setitem__, client=client)
        tuned = _cost_summary("2 workers, pinclear run_chunks (tuned malloc)", outs)
    print(
        f"  worker / in-process CPU per chunk: raw {raw / base:4.2f}, tuned {tuned / base:4.2f}; "
        f"tuned / two in-process side by side {tuned / pair:4.2f}",
        flush=True,
    )


def _searches() -> None:
    """Section 7 (``--searches``): allocate and a region sensitivity, in-process vs ``--workers 2``."""
    from pinclear.decisions import allocate, region_sensitivity
    from pinclear.execution import Execution
    from pinclear.mechanisms import load_mechanism

    mech, region, _ = paper_3r_family(region_n=(3, 8, 16))(0.12)
    gen = np.random.default_rng(0)
    qs = np.column_stack([gen.uniform(-1, 1, 48), gen.uniform(-1.4, -0.6, 48), gen.uniform(-1.6, -0.8, 48)])
    arm = load_mechanism("paper_3r")
    jobs = {
        "allocate, 48 poses x 2048 samples": lambda **kw: allocate(
            arm, qs, target_pf=0.01, n_samples=2048, seed=0, verify_cov=0.2, execution=Execution(**kw)
        ).to_dict(),
        "sensitivity mc, 384 poses x 1e6 samples": lambda **kw: region_sensitivity(
            mech, region, n_samples=10**6, seed=0, chunk_size=125_000, **kw
        ).to_dict(),
    }
    for label, job in jobs.items():
        t0 = time.perf_counter()
        local = job()
        wall_in = time.perf_counter() - t0
        with dask_client(workers=2) as client:
            client.wait_for_workers(2, timeout=120)
            t0 = time.perf_counter()
            remote = job(client=client)
            wall_dask = time.perf_counter() - t0
        same = {k: v for k, v in local.items() if k != "seconds"} == {
            k: v for k, v in remote.items() if k != "seconds"
        }
        print(
            f"  {label:<40} in-process {wall_in:6.2f} s  --workers 2 {wall_dask:6.2f} s  "
            f"x{wall_in / wall_dask:4.2f}  identical: {same}",
            flush=True,
        )


def _cluster_runs(args, ts, fam, samples, base, baselines):
    n = len(ts)
    with dask_client(workers=2) as client:  # what --workers 2 starts
        client.wait_for_workers(2, timeout=120)
        res, wall, compute = _sweep(ts, fam, samples, client=client)
        _report("--workers 2 (LocalCluster)", wall, compute, n, baselines, 2, _same(res, base))
    addr, sched, workers = _scheduler_processes(dict(os.environ))
    time.sleep(3)  # let the scheduler bind its port
    try:
        with dask_client(scheduler=addr) as client:  # what --scheduler does
            client.wait_for_workers(2, timeout=120)
            res, wall, compute = _sweep(ts, fam, samples, client=client)
            _report("--scheduler, 2 dask workers", wall, compute, n, baselines, 2, _same(res, base))
    finally:
        for p in [*workers, sched]:
            p.terminate()
        for p in [*workers, sched]:
            try:
                p.wait(30)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(30)
    if not args.one_worker:
        return
    cores = len(os.sched_getaffinity(0))
    for threads in sorted({1, cores}):
        with dask_client(workers=1, blas_threads=threads) as client:
            client.wait_for_workers(1, timeout=120)
            res, wall, compute = _sweep(ts, fam, samples, client=client)
            label = f"1 worker, {threads} BLAS thread(s)"
            _report(label, wall, compute, n, baselines, 1, _same(res, base))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--designs", type=int, default=35)
    ap.add_argument("--samples", type=float, default=1e6)
    ap.add_argument("--region-n", default="3,8,16")
    ap.add_argument("--one-worker", action="store_true", help="also 1 worker with 1 and all BLAS threads")
    ap.add_argument("--cost-designs", type=int, default=7, help="designs of the chunk-cost part")
    ap.add_argument("--cost-only", action="store_true", help="only the chunk-cost part")
    ap.add_argument(
        "--searches", action="store_true", help="only allocate and sensitivity, in-process vs 2 workers"
    )
    ap.add_argument("--in-process-only", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--cost-in-process", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    samples = int(args.samples)
    region_n = tuple(int(v) for v in args.region_n.split(","))
    t_max = np.sqrt(2.0) * PAPER_3R_TOTAL
    ts = np.linspace(0.02 * t_max, 0.98 * t_max, args.designs)
    cost_ts = np.linspace(0.02 * t_max, 0.98 * t_max, args.cost_designs)
    fam = paper_3r_family(region_n=region_n)
    if args.in_process_only:
        _, wall, compute = _sweep(ts, fam, samples)
        print(json.dumps({"wall": wall, "compute": compute}))
        return 0
    if args.cost_in_process:
        from pinclear.execution import run_chunks

        outs: dict = {}
        run_chunks(_timed_chunk, _cost_payloads(cost_ts, fam, samples), outs.__setitem__)
        print(json.dumps(outs))
        return 0
    sub_argv = ["--designs", str(args.designs), "--samples", str(args.samples), "--region-n", args.region_n]
    sub_argv += ["--cost-designs", str(args.cost_designs)]
    if args.searches:
        print("design searches (default BLAS threads in-process):", flush=True)
        _searches()
        return 0
    if args.cost_only:
        _chunk_costs(cost_ts, fam, samples, sub_argv)
        return 0
    print(
        f"Fig. 8 sweep: {args.designs} designs x {int(np.prod(region_n))} poses x {samples:.0e} samples, "
        f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores",
        flush=True,
    )
    n = len(ts)
    base, wall_default, compute = _sweep(ts, fam, samples)
    _report("in-process, default BLAS threads", wall_default, compute, n, {})
    wall_one, compute_one = _one_thread_in_process(sub_argv)
    _report("in-process, 1 BLAS thread", wall_one, compute_one, n, {"default": wall_default})
    baselines = {"1-thread": wall_one, "default": wall_default}
    _cluster_runs(args, ts, fam, samples, base, baselines)
    _chunk_costs(cost_ts, fam, samples, sub_argv)
    print(f"load average at the end {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
