"""``pinclear iso9283``: ISO 9283 pose accuracy and repeatability of a fleet of robots."""

from __future__ import annotations

import argparse
import math

from ..errors import InvalidParameterError
from .common import (
    add_execution_args,
    add_limits_arg,
    add_model_arg,
    add_output_args,
    execution_from_args,
    float_type,
    int_type,
    parse_floats,
    print_json,
)

__all__ = ["add_parser", "run"]


class _AppendValue(argparse._StoreAction):
    """Append one value per use (a store action, so ``--q -0.2,...`` takes a negative value)."""

    def __call__(self, parser, namespace, values, option_string=None):
        setattr(namespace, self.dest, [*(getattr(namespace, self.dest, None) or []), values])


def add_parser(sub) -> None:
    p = sub.add_parser(
        "iso9283",
        help="ISO 9283 AP, RP and vAP of a fleet of robots (random and loaded contact)",
        description="Simulated ISO 9283 test: CYCLES cycles per approach direction at the five "
        "poses of the ISO cube (or the given configurations), per robot (clearance sizes drawn "
        "once) and over a fleet; pose accuracy AP, repeatability RP and multi-directional "
        "accuracy variation vAP under the random and the loaded contact model (docs/iso9283.md). "
        "Text output in mm, JSON in SI units.",
    )
    p.add_argument("target", metavar="URDF_OR_NAME", help="a .urdf file or a serial robot name")
    p.add_argument("--frame", help="end-effector frame name (default: the robot's usual one)")
    p.add_argument(
        "--cube-centre",
        metavar="X,Y,Z",
        help="centre of the ISO cube in the base frame [m] (default: inside the reachable workspace)",
    )
    p.add_argument(
        "--cube-size", type=float_type(positive=True), metavar="S", help="edge of the ISO cube [m]"
    )
    p.add_argument(
        "--q",
        action=_AppendValue,
        metavar="Q1,Q2,...",
        help="a commanded configuration [rad, m] instead of the cube (repeat for several poses)",
    )
    add_limits_arg(p)
    p.add_argument(
        "--cycles", type=int_type(2), default=30, metavar="N", help="cycles per pose and approach (>= 2)"
    )
    p.add_argument("--fleet", type=int_type(1), default=1000, metavar="R", help="number of robots (>= 1)")
    p.add_argument(
        "--contact",
        choices=["random", "loaded", "both"],
        default="both",
        help="contact model: random (the paper's), loaded (directions from the joint loads) or both",
    )
    p.add_argument("--load", metavar="FILE.toml", help="the [load] table of this TOML file (loaded contact)")
    p.add_argument("--payload", metavar="MASS@FRAME", help="a point payload, e.g. 3@tool0 (kg at a frame)")
    p.add_argument(
        "--clearances", metavar="FILE.toml", help="clearance spec (TOML); default: the paper's values"
    )
    p.add_argument(
        "--cov", type=float_type(nonnegative=True), default=None, metavar="C", help="coefficient of variation"
    )
    add_model_arg(p)
    p.add_argument(
        "--match-rp",
        type=float_type(positive=True),
        metavar="RP_MM",
        help="datasheet or measured RP [mm] (worst pose): the clearance scale whose fleet median matches it",
    )
    p.add_argument(
        "--match-ap",
        type=float_type(positive=True),
        metavar="AP_MM",
        help="with --match-rp: measured AP [mm] (worst pose) to match as well",
    )
    p.add_argument(
        "--plot",
        metavar="FILE.png",
        help="write the figure (distributions and one robot's cloud); an existing file needs --force",
    )
    p.add_argument("--force", action="store_true", help="overwrite an existing --plot file")
    p.add_argument("--seed", type=int_type(0), default=0, metavar="S", help="random seed (default 0)")
    add_execution_args(p)
    add_output_args(p)
    p.set_defaults(run=run)


def _spec_and_load(args: argparse.Namespace):
    from dataclasses import replace

    from ..clearance import ClearanceSpec, load_clearance_toml
    from ..loads import LoadSpec, load_load_toml, parse_payload

    spec = load_clearance_toml(args.clearances) if args.clearances else ClearanceSpec()
    if args.cov is not None:
        spec = spec.with_cov(args.cov)
    contacts = ("random", "loaded") if args.contact == "both" else (args.contact,)
    if "loaded" not in contacts and (args.load or args.payload):
        raise InvalidParameterError("--load and --payload need --contact loaded or both")
    load = load_load_toml(args.load) if args.load else LoadSpec()
    if args.payload:
        load = replace(load, payload=parse_payload(args.payload))
    return spec, load, contacts


def run(args: argparse.Namespace) -> int:
    from .._io import check_output_file
    from ..execution import Execution
    from ..iso9283 import commanded_poses, iso9283, joint_scales, match_scale
    from ..mechanisms import load_mechanism

    if args.match_ap is not None and args.match_rp is None:
        raise InvalidParameterError("--match-ap needs --match-rp")
    plot = check_output_file(args.plot, "--plot", force=args.force)
    spec, load, contacts = _spec_and_load(args)
    mech = load_mechanism(args.target, frame=args.frame, clearance=spec)
    if args.q:
        if args.cube_centre or args.cube_size:
            raise InvalidParameterError("give either --q or --cube-centre/--cube-size, not both")
        poses = commanded_poses(
            mech, qs=[parse_floats(q, "--q") for q in args.q], allow_outside_limits=args.allow_outside_limits
        )
    else:
        centre = parse_floats(args.cube_centre, "--cube-centre") if args.cube_centre else None
        poses = commanded_poses(mech, cube_centre=centre, cube_size=args.cube_size)
    options = {"cycles": args.cycles, "fleet": args.fleet, "model": args.model, "seed": args.seed}
    with execution_from_args(args, desc="iso9283 blocks") as (client, _progress):
        execution = Execution(client=client)
        report = iso9283(
            mech, poses, contacts=contacts, load=load, robot=args.target, execution=execution, **options
        )
    matches = {}
    if args.match_rp is not None:
        for c in contacts:
            found = match_scale(
                mech,
                poses,
                rp=args.match_rp * 1e-3,
                ap=None if args.match_ap is None else args.match_ap * 1e-3,
                contact=c,
                result=report.results[c],
                load=load,
                **options,
            )
            matches[c] = {m: v.to_dict() for m, v in found.items()}
            if args.model == "linear":
                for m, sm in found.items():
                    matches[c][m]["joint_alone_scale"] = joint_scales(report.results[c], m, sm.target)
    if plot is not None:
        from ..iso9283.figure import plot_iso9283

        plot_iso9283(report, plot)
    if args.json:
        from .output import result_document

        out = result_document(
            "iso9283", report.to_dict(), robot=mech.name, frame=mech.frame_name, clearance=spec.to_dict()
        )
        if load is not None and "loaded" in contacts:
            out["load"] = load.to_dict()
        if matches:
            out["match"] = matches
        print_json(out)
        return 0
    print(report.text())
    for c, per_metric in matches.items():
        for m, v in per_metric.items():
            lo, hi = v["scale_interval_95"]
            achieved = v["achieved_median_m"]
            check = ""
            if achieved is not None and math.isfinite(achieved):
                check = f" (rerun: {1e3 * achieved:.4f} mm)"
            print(
                f"{c}: clearance scale {v['scale']:.4g} +/- {v['scale_std_error']:.2g} (95% {lo:.4g} .. "
                f"{hi:.4g}) gives a fleet median worst-pose {m.upper()} of {1e3 * v['target_m']:.4g} mm"
                + check
            )
            alone = v.get("joint_alone_scale")
            if alone:
                cells = ", ".join(f"{j} {k:.3g}" for j, k in alone.items())
                print(f"  each joint's clearance alone would need the scale: {cells}")
    if plot is not None:
        print(f"figure: {plot}")
    return 0
