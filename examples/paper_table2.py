"""Table 2 of the paper redone for the 3R arm at pinclear's own 11 poses, by every method.

The paper's figure with its poses (Fig. 4) is missing from the text, so its poses
a-k cannot be reproduced. The 11 poses below are **pinclear's own**, named P01-P11
with their end-effector position (x, z) [m]: they span the arm's workspace in the x-z
plane (``theta_1 = 0``, ``y = d_3``) from retracted (``theta_3 = 60 deg``, the end
effector 8 cm from the base) to fully extended (``theta_3 = -90 deg``, 25 cm);
``e_T`` does not depend on ``theta_1``. Do not compare a row with the paper's row of
the same rank.

Columns: Monte Carlo (1e6 samples, the paper's reference); FORM and SORM as in the
paper with exact derivatives (one search from the origin, nearest design point,
Breitung: ``variant="single"``); the same with the paper's finite differences
(``variant="paper-fd"``: step ``iota = 1e-4`` in the standard-normal coordinates,
tolerance ``epsilon = 1e-3``); the same with the step ``iota`` read in physical units
(metres/radians of each clearance parameter: ``*_fd_physical``); ``sorm_flipped``:
Breitung's formula with the curvature signs reversed at the paper-fd design point
(the value a sign slip in the curvatures would give); FORM and SORM over every design
point (series system); importance sampling (mixture over the design points, 1% CoV)
and the exact conditional method, each with wall time [s], limit-state evaluations
and whether its diagnostics trust it.

Usage::

    python examples/paper_table2.py [OUT.csv] [--samples N] [--quiet]

``OUT.csv`` is the path of the CSV file written (default ``out/paper_table2.csv``).
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import tempfile
from pathlib import Path

import numpy as np
import pinocchio as pin

from pinclear.errors import ReliabilityError
from pinclear.mechanisms.robots import load_robot
from pinclear.mechanisms.serial import clearance_limit_state
from pinclear.reliability import estimate
from pinclear.reliability.form.paper_fd import EPSILON, IOTA, FiniteDifferenceLimitState
from pinclear.reliability.sorm import breitung


def physical_steps(ls) -> np.ndarray:
    """The step ``iota`` read in physical units, as steps in ``u``: ``iota / sigma_k``."""
    res = ls.clearances
    scale = np.concatenate([(res.means * res.cov[:, None]).ravel(), np.atleast_1d(res.sigma_q)])
    return IOTA / scale[: ls.dim]


def _row_values(col: str, res) -> dict:
    """The CSV cells of one method's result."""
    return {
        f"{col}_p_f": res.p_f,
        f"{col}_std_error": res.std_error,
        f"{col}_seconds": res.seconds,
        f"{col}_evaluations": res.n_evaluations,
        f"{col}_trusted": res.diagnostics.trusted,
        f"{col}_note": "; ".join(w[:60] for w in res.diagnostics.warnings[:2]),
    }


def _cell(col: str, name: str, opts: dict, ls, fd_physical) -> dict:
    """One method at one pose (its failure as a note, not an exception)."""
    target = fd_physical if col.endswith("_fd_physical") else ls
    try:
        res = estimate(target, name, seed=0, **opts)
    except ReliabilityError as exc:
        empty = dict.fromkeys(("p_f", "std_error", "seconds", "evaluations", "trusted"))
        return {**{f"{col}_{k}": v for k, v in empty.items()}, f"{col}_note": str(exc)[:80]}
    out = _row_values(col, res)
    if col == "sorm_paper_fd":
        dp = res.design_points[0]
        out["sorm_flipped_p_f"] = breitung(dp.beta, -np.asarray(dp.curvatures))
        out["kappa_min"], out["kappa_max"] = float(np.min(dp.curvatures)), float(np.max(dp.curvatures))
    return out


#: pinclear's own poses (not the paper's a-k): (name, theta_1, theta_2, theta_3) [deg],
#: retracted to extended; the name's (x, z) [m] is in the CSV and the printed table.
POSES = [
    ("P01", 0.0, -90.0, 60.0),
    ("P02", 0.0, 45.0, 30.0),
    ("P03", 0.0, -90.0, 30.0),
    ("P04", 0.0, 0.0, 0.0),
    ("P05", 0.0, -45.0, 0.0),
    ("P06", 0.0, -90.0, 0.0),
    ("P07", 0.0, 45.0, 0.0),
    ("P08", 0.0, 0.0, -30.0),
    ("P09", 0.0, -90.0, -30.0),
    ("P10", 0.0, 0.0, -60.0),
    ("P11", 0.0, -45.0, -90.0),
]


def methods(samples: int) -> list[tuple[str, str, dict]]:
    """(column, registry name, options) of every column."""
    return [
        ("mc", "mc", {"n_samples": samples}),
        ("form_paper", "form", {"variant": "single"}),
        ("form_paper_fd", "form", {"variant": "paper-fd"}),
        ("form_fd_physical", "form", {"variant": "single", "tol": EPSILON}),
        ("form_multi", "form", {}),
        ("sorm_paper", "sorm", {"formula": "breitung", "variant": "single"}),
        ("sorm_paper_fd", "sorm", {"formula": "breitung", "variant": "paper-fd"}),
        ("sorm_fd_physical", "sorm", {"formula": "breitung", "variant": "single", "tol": EPSILON}),
        ("sorm_multi", "sorm", {"formula": "breitung"}),
        ("is", "is", {"target_cov": 0.01}),
        ("exact", "exact", {"target_cov": 0.01}),
    ]


def run(samples: int, quiet: bool) -> list[dict]:
    """All rows of the study."""
    robot = load_robot("paper_3r")
    model, data = robot.model, robot.model.createData()
    fid = model.getFrameId("ee")
    rows = []
    cols = methods(samples)
    try:
        from tqdm import tqdm

        bar = tqdm(total=len(POSES) * len(cols), disable=quiet or not sys.stderr.isatty())
    except ImportError:  # pragma: no cover
        bar = None
    for label, *deg in POSES:
        q = np.radians(deg)
        pin.framesForwardKinematics(model, data, q)
        pos = data.oMf[fid].translation.copy()
        ls = clearance_limit_state(model, data, q, "ee")
        row = {
            "pose": label,
            "theta1_deg": deg[0],
            "theta2_deg": deg[1],
            "theta3_deg": deg[2],
            "x": pos[0],
            "y": pos[1],
            "z": pos[2],
        }
        fd_physical = FiniteDifferenceLimitState(ls, step=physical_steps(ls))
        for col, name, opts in cols:
            row.update(_cell(col, name, opts, ls, fd_physical))
            if bar is not None:
                bar.update()
        rows.append(row)
    if bar is not None:
        bar.close()
    return rows


def _fmt(v) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, bool):
        return "yes" if v else "NO"
    if isinstance(v, float):
        return "0" if v == 0 else f"{v:.3g}"
    return str(v)


def reference(row: dict) -> tuple[float | None, str]:
    """The most accurate trusted estimate of the row: exact, then IS, then MC."""
    for col in ("exact", "is", "mc"):
        p = row.get(f"{col}_p_f")
        if p is not None and row.get(f"{col}_trusted"):
            return p, col
    return None, "none"


def table(rows: list[dict], samples: int) -> str:
    """The printed table: p_f, then time and evaluations, then trust."""
    cols = [c for c, _, _ in methods(samples)]
    lines = []
    head = ["pose", "x,z [m]"] + cols + ["sorm_flipped", "ref"]
    lines.append("p_f (ratio to the reference in brackets for FORM/SORM; * = untrusted)")
    lines.append(" | ".join(head))
    for r in rows:
        ref, ref_name = reference(r)
        cells = [r["pose"], f"{r['x']:.3f},{r['z']:.3f}"]
        for c in cols:
            p = r[f"{c}_p_f"]
            s = _fmt(p)
            if p is not None and c.startswith(("form", "sorm")) and ref:
                s += f" ({p / ref:.2g})"
            if r[f"{c}_trusted"] is False:
                s += "*"
            cells.append(s)
        cells.append(_fmt(r.get("sorm_flipped_p_f")))
        cells.append(ref_name)
        lines.append(" | ".join(cells))
    lines.append("")
    lines.append("wall time [s] / limit-state evaluations")
    lines.append(" | ".join(["pose"] + cols))
    for r in rows:
        cells = [r["pose"]]
        for c in cols:
            t, n = r[f"{c}_seconds"], r[f"{c}_evaluations"]
            cells.append("n/a" if t is None else f"{t:.3f} / {n}")
        lines.append(" | ".join(cells))
    return "\n".join(lines)


def write_csv(rows: list[dict], path: Path) -> None:
    """Write atomically (temporary file, then rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
    with os.fdopen(fd, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(dict.fromkeys(k for r in rows for k in r)))
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if v is None else v) for k, v in r.items()})
    os.replace(tmp, path)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "out",
        nargs="?",
        default="out/paper_table2.csv",
        type=Path,
        metavar="OUT.csv",
        help="path of the CSV file to write (default: out/paper_table2.csv; its folder is created)",
    )
    parser.add_argument(
        "--samples",
        type=int,
        default=1_000_000,
        help="Monte Carlo samples per pose, a count (default 1000000)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    args = parser.parse_args(argv)
    rows = run(args.samples, args.quiet)
    write_csv(rows, args.out)
    print(table(rows, args.samples))
    print(f"\nwritten {args.out}")
    missing = [r["pose"] for r in rows if r["exact_p_f"] is None]
    if missing:
        print("method 'exact' not available: reference is IS (or MC) where trusted")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
