"""A command imports what it runs: ``pinclear pf`` on a serial arm against the import floor.

Both are measured in the same run, interleaved, in fresh interpreters (median of
``--repeats`` wall times each, ``OPENBLAS_NUM_THREADS=1``, bytecode cached in a
temporary directory as an installed package has it):

* the floor: ``python -c "import numpy, pinocchio"``;
* ``pinclear pf urdf/paper_3r.urdf --frame ee --q 0.3,-1.0,-1.2`` (``python -m pinclear``).

It prints both medians, their ratio (target <= 1.6) and the pinclear modules ``pf``
loads (``--modules``).

    PYTHONPATH=. python benchmarks/bench_imports.py [--repeats 15] [--modules]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FLOOR = [sys.executable, "-c", "import numpy, pinocchio"]
PF = [sys.executable, "-m", "pinclear", "pf", "urdf/paper_3r.urdf", "--frame", "ee", "--q", "0.3,-1.0,-1.2"]
TARGET = 1.6


#: Bytecode cache of the measured runs (an installed package has its ``.pyc`` files; a
#: shell with ``PYTHONDONTWRITEBYTECODE`` would recompile every module each run).
PYCACHE = tempfile.mkdtemp(prefix="pinclear-bench-pycache-")


def _env() -> dict[str, str]:
    path = os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p)
    env = dict(os.environ, PYTHONPATH=path, OPENBLAS_NUM_THREADS="1", PYTHONPYCACHEPREFIX=PYCACHE)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def wall(cmd: list[str]) -> float:
    """Seconds one fresh interpreter takes to run ``cmd``."""
    start = time.perf_counter()
    subprocess.run(cmd, cwd=ROOT, env=_env(), check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def pf_modules() -> list[str]:
    """The pinclear modules (and ``importlib.metadata``) ``pf`` leaves in ``sys.modules``."""
    code = (
        "import contextlib, io, json, sys\nfrom pinclear.cli import main\n"
        f"with contextlib.redirect_stdout(io.StringIO()):\n    main({PF[3:]!r})\n"
        "print(json.dumps(sorted(m for m in sys.modules "
        "if m.startswith('pinclear') or m == 'importlib.metadata')))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, env=_env(), check=True, capture_output=True, text=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    global ROOT
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--modules", action="store_true", help="also list the modules pf loads")
    parser.add_argument("--root", type=Path, default=ROOT, help="the checkout to measure (default: this one)")
    args = parser.parse_args(argv)
    ROOT = args.root.resolve()
    wall(FLOOR), wall(PF)  # warm the file cache
    floor, pf = [], []
    for _ in range(args.repeats):  # interleaved: a load change hits both
        floor.append(wall(FLOOR))
        pf.append(wall(PF))
    shutil.rmtree(PYCACHE, ignore_errors=True)
    f, p = statistics.median(floor), statistics.median(pf)
    print(f"floor  import numpy, pinocchio   {1e3 * f:7.0f} ms (median of {args.repeats})")
    print(f"pinclear pf (serial 3R)         {1e3 * p:7.0f} ms")
    print(f"ratio                           {p / f:7.2f}x  (target <= {TARGET}x)")
    modules = pf_modules()
    print(f"pf loads {sum(m.startswith('pinclear') for m in modules)} pinclear modules")
    if args.modules:
        print("\n".join(modules))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
