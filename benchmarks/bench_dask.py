"""The Fig. 8 sweep in-process vs on Dask: speed-up and per-chunk overhead.

The paper's 3R family (:func:`pinclear.paper.family.paper_3r_family`, torus part of
Eq. 18 with ``region_n`` points, ``a2 + d4 = 0.25 m``) is swept over ``--designs``
values of ``t`` at ``--samples`` samples per pose (default 1e6), one design per chunk:

1. in-process (the baseline, measured in the same run);
2. on a 2-worker ``distributed.LocalCluster`` (``client=``), one thread per worker;
3. through ``--scheduler``: a separately started ``dask scheduler`` and two
   ``dask worker`` processes (``--nthreads 1``), stopped afterwards by their handles.

Per-chunk overhead = ``(wall x workers - sum of the chunks' own compute time) / chunks``,
as a fraction of the mean chunk compute time (the work a worker does inside
``workspace_gri``, timed on the worker). Every distributed result is checked equal,
bit for bit, to the in-process one. Run::

    PYTHONPATH=. python benchmarks/bench_dask.py [--designs 35] [--samples 1e6] [--region-n 3,8,16]

Timings on a machine loaded by other work are noisy: read the ratios, not the seconds.
"""

from __future__ import annotations

import argparse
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


def _run(label, ts, fam, samples, baseline=None, **kw):
    t0 = time.perf_counter()
    res = sweep("t", ts, fam, n_samples=samples, seed=0, **kw)
    wall = time.perf_counter() - t0
    compute = float(sum(r.seconds for r in res.results))
    if baseline is not None:
        same = all(
            a.gri == b.gri and a.std_error == b.std_error and np.array_equal(a.p_f, b.p_f)
            for a, b in zip(res.results, baseline[0].results, strict=True)
        )
        workers = 2
        overhead = (wall * workers - compute) / len(ts)
        mean_chunk = compute / len(ts)
        print(
            f"{label:<28} wall {wall:8.2f} s  speed-up {baseline[1] / wall:5.2f}x  "
            f"chunk {mean_chunk:6.2f} s  overhead/chunk {overhead:6.3f} s "
            f"({100 * overhead / mean_chunk:5.1f}% of a chunk)  identical: {same}"
        )
    else:
        print(f"{label:<28} wall {wall:8.2f} s  (baseline)  chunk {compute / len(ts):6.2f} s")
    return res, wall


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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--designs", type=int, default=35)
    ap.add_argument("--samples", type=float, default=1e6)
    ap.add_argument("--region-n", default="3,8,16")
    args = ap.parse_args(argv)
    import distributed

    samples = int(args.samples)
    region_n = tuple(int(v) for v in args.region_n.split(","))
    t_max = np.sqrt(2.0) * PAPER_3R_TOTAL
    ts = np.linspace(0.02 * t_max, 0.98 * t_max, args.designs)
    fam = paper_3r_family(region_n=region_n)
    print(
        f"Fig. 8 sweep: {args.designs} designs x {int(np.prod(region_n))} poses x {samples:.0e} samples, "
        f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores"
    )
    base = _run("in-process", ts, fam, samples)
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=50
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        client.wait_for_workers(2, timeout=120)
        _run("LocalCluster, 2 workers", ts, fam, samples, baseline=base, client=client)
    env = dict(os.environ)
    addr, sched, workers = _scheduler_processes(env)
    time.sleep(3)  # let the scheduler bind its port
    try:
        with dask_client(scheduler=addr) as client:  # what --scheduler does
            client.wait_for_workers(2, timeout=120)
            _run("--scheduler, 2 dask workers", ts, fam, samples, baseline=base, client=client)
    finally:
        for p in [*workers, sched]:
            p.terminate()
        for p in [*workers, sched]:
            try:
                p.wait(30)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(30)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
