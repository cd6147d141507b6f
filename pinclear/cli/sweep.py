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
    csv = "gri_vs_t.csv"        # output file inside --out (default sweep.csv)
    plot = "fig8_gri_gci.png"   # optional figure inside --out (none when not given)

With --out DIR every finished design is kept in a results store and the files are built
from it (as `pinclear paper` does, docs/distributed.md):

* a new run keeps its designs in DIR.partial/ while it runs; after Ctrl-C, SIGTERM or a
  crash the same command resumes from them;
* the files are written into a temporary sibling of DIR renamed onto DIR when they are
  complete (with the store in DIR/store): DIR is the previous complete result or nothing;
* the same command on a complete DIR rebuilds its files from DIR/store, recomputing
  nothing; a different spec (samples, seed, the study file, ...) is refused in one line
  naming the difference, unless --force (recompute everything).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

from .._io import inside
from ..errors import InvalidParameterError
from . import shared
from .common import (
    add_estimate_args,
    add_execution_args,
    clearance_from_study,
    execution_from_args,
    option,
    print_json,
    progress_enabled,
    refuse_loaded,
)
from .duration import report_duration
from .gri import load_study

__all__ = ["add_parser", "run"]

SWEEP_KEYS = {"family", "parameter", "linspace", "values", "total", "d3", "region_n", "csv", "plot"}


def add_parser(sub) -> None:
    p = shared.command_parser(sub, "sweep", "GRI and GCI along a family of designs (TOML study)", __doc__)
    p.add_argument("study", type=Path, metavar="STUDY.toml", help="TOML study file with a [sweep] table")
    p.add_argument(
        "--out",
        default=None,
        metavar="DIR",
        help="directory for the CSV (and the plot when the study names one); created, written whole "
        "at the end (the same command on a complete result rebuilds it from DIR/store, an unfinished "
        "one resumes from DIR.partial)",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="recompute everything, replacing a result (or an unfinished run) of another spec",
    )
    add_estimate_args(p, shared_by="designs")
    shared.add_study_model_args(p)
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


def run_spec(args, study: dict, clearance, chosen: dict) -> dict:
    """Everything that determines a sweep's files: the study file's contents, the options
    over it, the clearance spec they resolve to and the version (``--out``'s spec)."""
    from .._version import __version__

    return {
        "command": "sweep",
        "study": {k: v for k, v in study.items() if k != "_dir"},
        "cli": {k: getattr(args, k, None) for k in ("clearances", "cov", "e_max", "component", "model")},
        **chosen,
        "clearance_spec": clearance.to_dict(),
        "pinclear_version": __version__,
    }


def _outputs(args, table: dict, spec: dict) -> dict | None:
    """The checked output plan (before any computation), or None without --out."""
    from ..execution.staged import output_target

    if args.out is None:
        return None
    target = output_target(args.out, spec, force=args.force)
    out = target.out
    csv = inside(out, table.get("csv", "sweep.csv"), "[sweep] csv")
    plot = inside(out, table["plot"], "[sweep] plot") if "plot" in table else None
    return {
        "target": target,
        "spec": spec,
        "csv": csv.relative_to(out),
        "plot": None if plot is None else plot.relative_to(out),
    }


def _write(tmp: Path, outputs: dict, result) -> None:
    """Write the CSV (and plot) into ``tmp`` (the staging directory renamed onto --out)."""
    (tmp / outputs["csv"]).parent.mkdir(parents=True, exist_ok=True)
    result.write_csv(tmp / outputs["csv"], ["t", "a2", "d4", "gri", "gri_std_error", "gci"])
    if outputs["plot"] is not None:
        from ..plots import plot_design_sweep

        (tmp / outputs["plot"]).parent.mkdir(parents=True, exist_ok=True)
        plot_design_sweep(
            tmp / outputs["plot"],
            result.values,
            result.gri,
            result.gci,
            gri_std_error=result.gri_std_error,
            xlabel="t = sqrt(2) a2 [m]",
        )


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
    refuse_loaded(args, spec, "sweep")
    from ..workspace.regions_table import positive_counts

    region_n = positive_counts(table.get("region_n", [3, 8, 16]), "[sweep] region_n")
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
    if samples is not None and samples < 1:
        raise InvalidParameterError(
            f"samples={samples} (--samples or the study's) must be a positive integer"
        )
    from .gri import _with_model

    _with_model(None, method, args.model)  # nonlinear: mc or mc-cv; mc-cv: nonlinear only
    if args.model == "nonlinear":
        from functools import partial

        family = partial(_nonlinear_design, family)
    on_unreachable = study.get("on_unreachable", "error")
    chosen = {"method": method, "samples": samples, "seed": seed, "on_unreachable": on_unreachable}
    family_spec = {"family": family_name, "total": float(total), "d3": float(d3), "region_n": region_n}
    store_spec = {"family": family_spec, "clearance": spec.to_dict()}
    outputs = _outputs(args, table, run_spec(args, study, spec, chosen))
    written = []
    if outputs is not None:  # OUT/store keeps every design: reruns resume or rebuild
        result = _sweep_staged(args, sweep, ts, family, chosen, store_spec, outputs)
        out = outputs["target"].out
        written = [out / outputs["csv"]] + ([] if outputs["plot"] is None else [out / outputs["plot"]])
    else:
        estimated, started = _check_duration(args, family, ts, chosen), time.perf_counter()
        if args.scheduler is not None or args.workers is not None:
            result = _sweep_chunked(args, sweep, ts, family, chosen)
        else:
            result = _sweep_in_process(args, sweep, ts, family, chosen)
        report_duration(estimated, time.perf_counter() - started, "sweep")
    if args.json:
        from .output import result_document

        body = {**result.to_dict(), "method": method, "files": [str(p) for p in written]}
        frame = getattr(family(float(ts[0]))[0], "frame", "")  # the family's end effector (every design's)
        print_json(result_document("sweep", body, robot=family_name, frame=frame, clearance=spec.to_dict()))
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


def _sweep_chunked(args, sweep, ts, family, chosen: dict, store=None, store_spec=None):
    """The sweep through the execution layer (one chunk per design; ``store``: each kept there)."""
    from ..execution import Execution

    with execution_from_args(args, desc="designs") as (client, progress):
        execution = Execution(client=client, store=store, store_spec=store_spec)
        return sweep("t", ts, family, **_sweep_options(chosen), progress=progress, execution=execution)


def _sweep_staged(args, sweep, ts, family, chosen: dict, store_spec: dict, outputs: dict):
    """The sweep with its designs in a results store and its files built from it
    (:func:`pinclear.execution.staged.run_staged`), in-process or on a cluster."""
    from ..execution.staged import RUN_KEY, chunks_done, run_staged

    target, spec = outputs["target"], outputs["spec"]
    done, _ = chunks_done(target.stored, "sweep", len(ts))
    estimated = None
    if done < len(ts):  # a complete result is rebuilt without a pilot
        estimated = _check_duration(args, family, ts, chosen, designs=len(ts) - done)
    started = time.perf_counter()
    got = []

    def compute(work: Path):
        result = _sweep_chunked(
            args, sweep, ts, family, chosen, store=work / "sweep", store_spec={RUN_KEY: spec, **store_spec}
        )
        got.append(result)
        return result, result.details["chunks_computed"], result.details["chunks_resumed"]

    quiet = bool(getattr(args, "quiet", False))
    run_staged(
        target,
        spec,
        {"sweep": len(ts)},
        compute,
        lambda tmp, result: _write(tmp, outputs, result),
        command="sweep",
        quiet=quiet,
    )
    report_duration(estimated, time.perf_counter() - started, "sweep")
    return got[0]


def _check_duration(args, family, ts, chosen: dict, designs: int | None = None) -> float | None:
    """The timed pilot on the first design's region, extrapolated to ``designs`` (default:
    every design) x poses x samples."""
    from .gri import check_gri_duration

    mech, region, _ = family(float(ts[0]))
    return check_gri_duration(
        args,
        mech,
        region,
        chosen,
        designs=len(ts) if designs is None else designs,
        command="sweep",
        hint="ask for fewer samples, fewer designs or a coarser region_n in the study",
    )


def _sweep_options(chosen: dict) -> dict:
    """The :func:`~pinclear.design.sweep` options of the study and command line."""
    return {
        "method": chosen["method"],
        "n_samples": chosen["samples"],
        "seed": chosen["seed"],
        "on_unreachable": chosen["on_unreachable"],
    }


def _sweep_in_process(args, sweep, ts, family, chosen: dict):
    bar = None
    if progress_enabled(args):
        from tqdm import tqdm

        bar = tqdm(total=len(ts), desc="designs", unit="design", file=sys.stderr)
    result = sweep(
        "t",
        ts,
        family,
        **_sweep_options(chosen),
        progress=(lambda k: bar.update(1)) if bar else None,
    )
    if bar:
        bar.close()
    return result
