"""``pinclear sweep STUDY.toml``: GRI and GCI along a one-parameter family of designs.

The study file names a design family and its parameter values::

    method = "mc"
    samples = 100000
    seed = 0
    [sweep]
    family = "paper_3r"         # the 3R of the paper, a2 + d4 = total, torus of Eq. 18
    parameter = "t"             # "t" (= sqrt(2) a2) or "a2"
    linspace = [0.01, 0.35, 35] # or values = [...]
    total = 0.25                # a2 + d4 [m]
    d3 = 0.01                   # [m]
    region_n = [3, 8, 16]       # torus points per axis
    csv = "gri_vs_t.csv"        # optional output file (relative to --out)
    plot = "fig8_gri_gci.png"   # optional
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from ..errors import InvalidParameterError
from .common import (
    add_clearance_args,
    add_execution_args,
    add_model_arg,
    add_output_args,
    clearance_from_study,
    execution_from_args,
    execution_requested,
    option,
    print_json,
    progress_enabled,
)
from .gri import _counts, load_study

__all__ = ["add_parser", "run"]

SWEEP_KEYS = {"family", "parameter", "linspace", "values", "total", "d3", "region_n", "csv", "plot"}


def add_parser(sub) -> None:
    p = sub.add_parser(
        "sweep",
        help="GRI and GCI along a family of designs (TOML study)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("study", type=Path, help="TOML study file with a [sweep] table")
    p.add_argument("--out", type=Path, default=None, help="directory for the CSV and plot")
    p.add_argument("--method", default=None)
    p.add_argument("--samples", type=int, default=None)
    p.add_argument("--seed", type=int, default=None)
    add_clearance_args(p)
    add_model_arg(p)
    add_output_args(p)
    add_execution_args(p)
    p.set_defaults(run=run)


def _values(table: dict) -> np.ndarray:
    if ("linspace" in table) == ("values" in table):
        raise InvalidParameterError(
            "[sweep] needs exactly one of linspace = [start, stop, num] or values = [...]"
        )
    if "values" in table:
        vals = table["values"]
        if (
            not isinstance(vals, list)
            or not vals
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals)
        ):
            raise InvalidParameterError(f"[sweep] values={vals!r} must be a non-empty list of numbers")
        return np.array(vals, dtype=float)
    ls = table["linspace"]
    if not (
        isinstance(ls, list)
        and len(ls) == 3
        and all(isinstance(v, (int, float)) for v in ls)
        and int(ls[2]) == ls[2]
        and ls[2] >= 1
    ):
        raise InvalidParameterError(f"[sweep] linspace={ls!r} must be [start, stop, num] with num >= 1")
    return np.linspace(float(ls[0]), float(ls[1]), int(ls[2]))


def _nonlinear_design(family, value: float):
    """``family(value)`` with the mechanism under the exact (nonlinear) error model."""
    from ..mechanisms.nonlinear import with_model

    mech, region, lengths = family(value)
    return with_model(mech, "nonlinear"), region, lengths


def run(args: argparse.Namespace) -> int:
    from ..design import sweep
    from ..paper.family import paper_3r_family

    study = load_study(args.study)
    table = study.get("sweep")
    if not isinstance(table, dict):
        raise InvalidParameterError(f'study file "{args.study}" has no [sweep] table')
    unknown = sorted(set(table) - SWEEP_KEYS)
    if unknown:
        raise InvalidParameterError(f"[sweep]: unknown key {unknown[0]!r}; valid keys: {sorted(SWEEP_KEYS)}")
    family_name = table.get("family", "paper_3r")
    if family_name != "paper_3r":
        raise InvalidParameterError(f"[sweep] family={family_name!r} is not valid; valid: ['paper_3r']")
    parameter = table.get("parameter", "t")
    if parameter not in ("t", "a2"):
        raise InvalidParameterError(f"[sweep] parameter={parameter!r} is not valid; valid: ['t', 'a2']")
    values = _values(table)
    total = table.get("total", 0.25)
    if (
        isinstance(total, bool)
        or not isinstance(total, (int, float))
        or not (math.isfinite(total) and total > 0)
    ):
        raise InvalidParameterError(f"[sweep] total={total!r} must be a positive length [m]")
    ts = values if parameter == "t" else values * math.sqrt(2.0)
    spec = clearance_from_study(args, study)
    region_n = _counts(table.get("region_n", [3, 8, 16]), "[sweep] region_n")
    d3 = table.get("d3", 0.01)
    if isinstance(d3, bool) or not isinstance(d3, (int, float)) or not math.isfinite(d3):
        raise InvalidParameterError(f"[sweep] d3={d3!r} must be a length [m]")
    family = paper_3r_family(
        d3=float(d3),
        total=total,
        region_n=region_n,
        clearance=spec,
        e_max=option(args, "e_max", study),
        component=option(args, "component", study),
    )
    method = args.method or study.get("method", "mc")
    samples = args.samples if args.samples is not None else study.get("samples")
    seed = args.seed if args.seed is not None else study.get("seed", 0)
    if args.model == "nonlinear":
        from functools import partial

        from .gri import _with_model

        _with_model(None, method, "nonlinear")  # refuses methods other than mc
        family = partial(_nonlinear_design, family)
    on_unreachable = study.get("on_unreachable", "error")
    if execution_requested(args):  # --out keeps every finished design in OUT/store
        family_spec = {"family": family_name, "total": float(total), "d3": float(d3), "region_n": region_n}
        with execution_from_args(args, desc="designs") as (client, progress):
            result = sweep(
                "t",
                ts,
                family,
                method=method,
                n_samples=samples,
                seed=seed,
                on_unreachable=on_unreachable,
                progress=progress,
                client=client,
                store=None if args.out is None else args.out / "store",
                store_spec={"family": family_spec, "clearance": spec.to_dict()},
            )
    else:
        result = _sweep_in_process(args, sweep, ts, family, method, samples, seed, on_unreachable)
    out_dir = args.out
    written = []
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        written.append(
            result.write_csv(
                out_dir / table.get("csv", "sweep.csv"), ["t", "a2", "d4", "gri", "gri_std_error", "gci"]
            )
        )
        from ..plots import plot_design_sweep

        written.append(
            plot_design_sweep(
                out_dir / table.get("plot", "sweep.png"),
                result.values,
                result.gri,
                result.gci,
                gri_std_error=result.gri_std_error,
                xlabel="t = sqrt(2) a2 [m]",
            )
        )
    if args.json:
        print_json({**result.to_dict(), "method": method, "files": [str(p) for p in written]})
        return 0
    print(f"{'t':>8} {'a2':>8} {'d4':>8} {'GRI':>11} {'+-':>9} {'GCI':>8}")
    for row in result.rows():
        se = row["gri_std_error"]
        print(
            f"{row['t']:8.4f} {row['a2']:8.4f} {row['d4']:8.4f} {row['gri']:11.4e} "
            f"{(se if se is not None else float('nan')):9.2e} {row['gci']:8.4f}"
        )
    for p in written:
        print(f"wrote {p}")
    return 0


def _sweep_in_process(args, sweep, ts, family, method, samples, seed, on_unreachable):
    bar = None
    if progress_enabled(args):
        from tqdm import tqdm

        bar = tqdm(total=len(ts), desc="designs", unit="design", file=sys.stderr)
    result = sweep(
        "t",
        ts,
        family,
        method=method,
        n_samples=samples,
        seed=seed,
        on_unreachable=on_unreachable,
        progress=(lambda k: bar.update(1)) if bar else None,
    )
    if bar:
        bar.close()
    return result
