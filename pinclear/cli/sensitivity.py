"""``pinclear sensitivity``: which clearance matters, at one pose (``--q``) or over a region.

The region options are those of ``pinclear gri`` (``--box``, ``--sphere``, ``--torus``,
``--paper-torus``, ``--joint-grid``, ``--points``, ``--n``, ``--study``), parsed by
its own functions. Over a region, ``--scheduler``/``--workers`` run the work in chunks on
Dask (``mc``: chunks of samples with their own seeds; ``exact``: chunks of poses); see
docs/distributed.md.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from pathlib import Path

from ..errors import BadRegionError, InvalidParameterError
from . import gri as gri_cli
from . import shared
from .common import (
    add_robot_args,
    execution_from_args,
    execution_requested,
    int_type,
    parse_floats,
    print_json,
    working,
)
from .duration import report_duration

__all__ = ["add_parser", "run"]

#: The ``pinclear gri`` options this command shares (destinations in its parser).
REGION_DESTS = (
    "study",
    "box",
    "sphere",
    "torus",
    "paper_torus",
    "joint_grid",
    "points",
    "n",
    "skip_unreachable",
)


def _region_actions():
    """The region options of ``pinclear gri``'s own parser (so the two never drift)."""
    holder = argparse.ArgumentParser(add_help=False)
    gri_cli.add_parser(holder.add_subparsers())
    parser = next(a for a in holder._actions if isinstance(a, argparse._SubParsersAction)).choices["gri"]
    return [a for a in parser._actions if a.dest in REGION_DESTS]


def add_parser(sub) -> None:
    p = shared.command_parser(
        sub,
        "sensitivity",
        "derivatives of p_f (or the GRI) with respect to every clearance parameter",
        __doc__,
    )
    add_robot_args(p)
    p.add_argument(
        "--q",
        help="one pose: joint values, comma-separated [rad for revolute, m for prismatic]; "
        "closed chains: the active joints",
    )
    shared.add_arm_model_args(p)
    p.add_argument(
        "--method",
        choices=["mc", "exact"],
        default="mc",
        help="mc (Monte Carlo score-function derivatives; default) or exact (conditional, angle samples)",
    )
    p.add_argument(
        "--samples",
        type=int_type(2),
        metavar="N",
        default=None,
        help="samples (mc: 100000; exact: 4096 angle samples)",
    )
    p.add_argument("--seed", type=int_type(0), metavar="S", default=0, help="random seed, >= 0 (default 0)")
    p.add_argument("--form", action="store_true", help="also the FORM importance factors (one pose)")
    shared.add_plot_args(
        p,
        "write the figure: elasticities and variance shares per joint (PNG); an existing file needs --force",
    )
    g = p.add_argument_group("region (instead of --q; the options of pinclear gri)")
    for action in _region_actions():
        g._add_action(action)
    shared.add_run_args(p, run)


def _region(args):
    region = gri_cli._cli_region(args)
    if region is None and args.study is not None:
        study = gri_cli.load_study(args.study)
        if "region" not in study:
            raise BadRegionError(f'study file "{args.study}" has no [region]')
        table = dict(study["region"])
        if args.n is not None:
            table["n"] = args.n
        region = gri_cli.region_from_table(table)
    return region


def region_label(region) -> str:
    """A short name of the region for the progress line."""
    return str(getattr(region, "label", None) or type(region).__name__)


def _summary(r, quantity: str = "p_f") -> str:
    """The text report; ``quantity`` is ``"GRI"`` over a region (the p_f's weighted mean)."""
    covs = ", ".join(f"{c:.4g}" for c in sorted(set(r.cov)))
    d = "dGRI" if quantity == "GRI" else "dp_f"
    lines = [
        f"pinclear sensitivity: {r.robot}, frame {r.frame!r}, {r.where}",
        f"  method   {r.method} ({r.n_samples} samples, seed {r.seed}), {r.seconds:.3g} s",
        f"  {quantity:<8} {r.p_f:.4g} +/- {r.std_error:.2g}   (e_max {r.e_max:g} m, clearance cov {covs})",
        f"  {d}/de_max {r.dpf_demax:.4g} +/- {r.dpf_demax_std_error:.2g} /m;  "
        f"{d}/dcov {r.dpf_dcov:.4g} +/- {r.dpf_dcov_std_error:.2g}",
        "  joint                 rank  elasticity         E[e_T^2] share",
    ]
    for j in sorted(r.joints, key=lambda j: j.rank):
        lines.append(
            f"  {j.name:<20}  {j.rank:>4}  {j.elasticity:+8.3f} +/- {j.elasticity_std_error:.3f}"
            f"  {j.variance_share:8.3f}"
        )
    lines.append(f"  joint                 parameter  mean        {d}/dmean      +/-        elasticity")
    for p in r.parameters:
        lines.append(
            f"  {p.joint:<20}  {p.parameter:<9}  {p.mean:<10.4g}  {p.dpf_dmean:+12.4g}"
            f"  {p.std_error:9.2g}  {p.elasticity:+8.3f}"
        )
    for fi in r.form_importance[:3]:
        top = ", ".join(f"{f['joint']}.{f['parameter']} {f['importance']:.2f}" for f in fi["factors"][:3])
        lines.append(f"  FORM design point beta {fi['beta']:.3f}: {top}")
    return "\n".join(lines)


def plot_sensitivity(path, r) -> Path:
    """The figure of :func:`pinclear.plots.sensitivity.plot_sensitivity`."""
    from ..plots.sensitivity import plot_sensitivity as plot

    return plot(path, r)


def _check_duration(args, mech, region, common: dict) -> float | None:
    """The timed pilot of the sensitivities on one pose (``--q``) or a few of the region's."""
    from ..decisions import region_sensitivity, sensitivity
    from .duration import check_duration, gri_pilot, workers_of

    samples = args.samples or (100_000 if args.method == "mc" else 4096)
    pilot: Callable[[int, int], object]
    if region is None:
        q = mech.pose(parse_floats(args.q, "--q"), allow_outside_limits=args.allow_outside_limits).q
        poses, pilot = 1, lambda p, s: sensitivity(mech, q, **{**common, "n_samples": s})
    else:

        def run(mechanism, quad, s: int):
            return region_sensitivity(mechanism, quad, on_unreachable="skip", **{**common, "n_samples": s})

        poses, pilot = gri_pilot(mech, region, run)
    hint = "ask for fewer samples" + ("" if region is None else " or a coarser region (--n)")
    return check_duration(
        pilot,
        poses=poses,
        samples=samples,
        yes=args.yes,
        command="sensitivity",
        hint=hint,
        shared=region is not None and args.method == "mc",  # common random numbers over the region
        workers=workers_of(args),
    )


def run(args: argparse.Namespace) -> int:
    from .._io import check_output_file
    from ..decisions import region_sensitivity, sensitivity

    check_output_file(args.plot, "--plot", force=args.force)  # before any work

    if args.samples is not None and args.samples < 2:
        raise InvalidParameterError(f"--samples {args.samples} must be an integer >= 2")
    if args.seed < 0:
        raise InvalidParameterError(f"--seed {args.seed} must be a non-negative integer")
    region = _region(args)
    if (region is None) == (args.q is None):
        raise InvalidParameterError("give either --q (one pose) or a region (--box, --sphere, ..., --study)")
    spec, load, mech = shared.arm_mechanism(args)
    if load is not None:
        return _mass_sensitivity(args, mech, load, region)
    common = {"method": args.method, "n_samples": args.samples, "seed": args.seed}
    estimated, started = _check_duration(args, mech, region, common), time.perf_counter()
    if region is None:
        if execution_requested(args):
            raise InvalidParameterError(
                "--scheduler/--workers split a region's work into chunks; one pose (--q) runs in-process"
            )
        with working(args, "sensitivity"):
            r = sensitivity(
                mech,
                parse_floats(args.q, "--q"),
                with_form=args.form,
                allow_outside_limits=args.allow_outside_limits,
                **common,
            )
    else:
        skip = "skip" if args.skip_unreachable else "error"
        with (
            execution_from_args(args, desc="sensitivity chunks") as (client, _progress),
            working(args, f"sensitivity over {region_label(region)}"),
        ):
            from ..execution.execution import Execution

            run_on = Execution(client=client) if client is not None else None
            r = region_sensitivity(mech, region, on_unreachable=skip, execution=run_on, **common)
    report_duration(estimated, time.perf_counter() - started, "sensitivity")
    if args.plot is not None:
        plot_sensitivity(args.plot, r)
    if args.json:
        shared.print_result(
            "sensitivity", {"quantity": "p_f" if region is None else "gri", **r.to_dict()}, mech, spec
        )
    else:
        print(_summary(r, "p_f" if region is None else "GRI"))
    return 0


def _mass_sensitivity(args, mech, load, region) -> int:
    """Loaded contact: ``d p_f / d m`` of the payload at one pose (the clearance
    derivatives assume the random model's layout and are not computed)."""
    from ..loads import LoadedMechanism, dpf_dmass

    if region is not None or load.payload is None:
        raise InvalidParameterError(
            "with --contact loaded, sensitivity gives dp_f/dmass of the payload at one pose: "
            "give --q and --payload MASS@FRAME (no region; the clearance derivatives take --contact random)"
        )
    lm = LoadedMechanism(mech, load)
    q = mech.pose(parse_floats(args.q, "--q")).q
    r = dpf_dmass(lm, q, seed=args.seed)
    if args.json:
        print_json({"contact": "loaded", "load": load.to_dict(), **r.to_dict()})
        return 0
    print(
        f"pinclear sensitivity: {mech.name}, loaded contact, payload {r.mass:g} kg at {load.payload.frame!r}"
    )
    print(f"  p_f         {r.p_f:.4g} ({r.method})")
    how = f"central difference, h = {r.step:.3g} kg"
    print(f"  dp_f/dmass  {r.dpf_dmass:.4g} 1/kg +/- {r.std_error:.2g} ({how})")
    if r.contact_changed:
        print("  warning     a contact flips between m - h and m + h: the derivative spans a jump")
    return 0
