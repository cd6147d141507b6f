"""``pinclear view``: a robot and its workspace cloud coloured by p_f or dexterity.

Examples::

    pinclear view paper_3r --color-by dexterity --html view.html
    pinclear view ur5 --frame tool0 --points 500 --e-max 1e-3 --html ur5.html
    pinclear view ur5 --open            # live, in a meshcat server pinclear starts
    pinclear view ur5 --contact loaded --payload 3@tool0 --html loaded.html
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

from . import view_contact
from .common import add_budget_arg, float_type, int_type
from .duration import add_yes_arg, report_duration

__all__ = ["add_parser", "run"]

DEFAULT_COV = 1.0 / 3.0
LAYERS = ("robot", "cloud", "isosurface", "slice", "worst_pose", "discontinuities")


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``view`` subcommand on an ``argparse`` subparsers object."""
    p = subparsers.add_parser(
        "view",
        help="show a robot with a workspace cloud coloured by p_f or dexterity (meshcat)",
        description=(
            "Draw the robot in meshcat with a cloud of end-effector positions at random "
            "joint configurations (uniform within the joint limits), coloured by the "
            "failure probability p_f (log scale) or the local dexterity 1/cond(J_t). "
            "Writes a standalone HTML page (--html) or shows it live (--open)."
        ),
    )
    p.add_argument(
        "robot",
        metavar="URDF_OR_NAME",
        help='a .urdf file or a robot name ("ur5", "paper_3r", ...)',
    )
    p.add_argument("--frame", default=None, help="end-effector frame (default: the robot's usual one)")
    _add_cloud_args(p)
    _add_output_args(p)
    _add_reliability_args(p)
    _add_layer_args(p)
    view_contact.add_args(p)
    p.set_defaults(run=run)
    return p


def _add_cloud_args(p: argparse.ArgumentParser) -> None:
    """Which configurations make the cloud, and what colours it."""
    p.add_argument(
        "--points",
        type=int_type(),
        default=1000,
        metavar="N",
        help="number of random configurations in the cloud (default 1000)",
    )
    p.add_argument(
        "--q-grid",
        type=int_type(),
        default=None,
        metavar="K",
        help="use a regular grid of K values per joint within the limits instead "
        "of random configurations (K**nq points)",
    )
    p.add_argument(
        "--color-by",
        choices=("pf", "dexterity"),
        default="pf",
        help="colour the points by p_f (default) or dexterity",
    )


def _add_output_args(p: argparse.ArgumentParser) -> None:
    """A standalone page or a live meshcat server."""
    out = p.add_mutually_exclusive_group()
    out.add_argument(
        "--html",
        type=str,
        default=None,
        metavar="OUT.html",
        help="write a standalone page (default: <robot>_view.html); an existing file needs --force",
    )
    out.add_argument(
        "--open",
        action="store_true",
        help="show it live in a meshcat server started by pinclear and open a browser",
    )
    p.add_argument("--force", action="store_true", help="overwrite an existing --html file")
    p.add_argument(
        "--zmq-url",
        default=None,
        help="with --open: use this running meshcat server instead of starting one",
    )
    p.add_argument(
        "--poses",
        type=int_type(),
        default=0,
        metavar="K",
        help="animate the robot through K of the cloud's configurations (default 0)",
    )


def _add_reliability_args(p: argparse.ArgumentParser) -> None:
    """The p_f of every point: threshold, clearances, samples, seed."""
    p.add_argument(
        "--e-max",
        type=float_type(),
        default=1e-3,
        metavar="E",
        help="admissible end-effector position error [m] (default 1e-3)",
    )
    p.add_argument(
        "--cov",
        type=float_type(),
        default=None,
        metavar="C",
        help="coefficient of variation of the clearances, dimensionless >= 0 (default 1/3)",
    )
    p.add_argument(
        "--samples",
        type=int_type(),
        default=20000,
        metavar="N",
        help="Monte Carlo samples per pose, a count (default 20000; p_f below 1/N reads 0)",
    )
    p.add_argument("--seed", type=int_type(), default=0, metavar="S", help="random seed, >= 0 (default 0)")
    p.add_argument(
        "--timeout", type=float_type(), default=10.0, metavar="S", help="seconds to wait for a meshcat server"
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar or messages")
    add_yes_arg(p)
    add_budget_arg(p)
    p.add_argument(
        "--clearances",
        type=Path,
        default=None,
        metavar="FILE.toml",
        help="clearance spec (default: the paper's)",
    )


def _add_layer_args(p: argparse.ArgumentParser) -> None:
    """The viewer's layers: iso-surface threshold, slice, what shows at load, a comparison."""
    p.add_argument(
        "--threshold",
        type=float,
        default=None,
        metavar="P",
        help="p_f of the iso-surface layer, in (0, 1] (default: the geometric middle of the colour range)",
    )
    p.add_argument(
        "--slice",
        default=None,
        metavar="AXIS=VALUE",
        help="slice plane through the cloud, e.g. z=0.3 [m] (default: z through the middle)",
    )
    p.add_argument(
        "--layers",
        default="robot,cloud,worst_pose,discontinuities",
        metavar="LIST",
        help="layers shown at load, of robot,cloud,isosurface,slice,worst_pose,discontinuities (all "
        "are drawn and toggled in the viewer's controls; discontinuities: the loaded contact's flips; "
        "default robot,cloud,worst_pose,discontinuities)",
    )
    p.add_argument(
        "--compare",
        type=Path,
        default=None,
        metavar="OTHER.toml",
        help="draw a second copy beside the first with this clearance spec (same poses and samples); "
        "its [joints.*] must name the robot's joints (checked first)",
    )
    p.add_argument(
        "--grid",
        type=int,
        default=None,
        metavar="N",
        help="closed chains: task-grid nodes per axis (default 41 planar, 11 spatial)",
    )


def _grid(model, k: int):
    import numpy as np

    if model.nq != model.nv:
        raise _err(f"--q-grid needs a model with nq == nv; this one has nq={model.nq}, nv={model.nv}")
    lo = np.array(model.lowerPositionLimit, dtype=float)
    hi = np.array(model.upperPositionLimit, dtype=float)
    bad = ~np.isfinite(lo) | ~np.isfinite(hi) | (hi - lo > 2 * math.pi)
    lo[bad], hi[bad] = -math.pi, math.pi
    from ..workspace.regions import check_points

    check_points([k] * model.nq, "--q-grid", f"lower --q-grid {k} (the grid has K**{model.nq} points)")
    axes = [np.linspace(a, b, k) for a, b in zip(lo, hi, strict=True)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, model.nq)


def _random_configurations(model, n: int, seed: int):
    """``n`` random configurations, sized against the memory budget first."""
    from .. import viz
    from .._budget import check_budget
    from ..workspace.regions import POSE_BYTES

    check_budget(n * (POSE_BYTES + 8 * model.nq), f"--points {n} configurations", "lower --points")
    return viz.sample_configurations(model, n, seed=seed)


def _check_cloud_duration(args, mech, qs) -> float | None:
    """The timed pilot of the p_f cloud on a few of its poses (serial arms): the estimated
    seconds of one cloud, or None (no pilot ran)."""
    from ..viz.clouds import _pf
    from .duration import check_duration

    def pilot(p: int, s: int):  # the p_f of the cloud's poses on shared samples (batched kernel)
        return _pf(mech, qs[:p], s, args.seed, None)

    hint = "ask for fewer samples or fewer points (--points, --q-grid)"
    return check_duration(
        pilot, poses=len(qs), samples=args.samples, yes=args.yes, command="view", hint=hint, shared=True
    )


def _err(msg: str):
    from ..errors import InvalidParameterError

    return InvalidParameterError(msg)


def _check_args(args) -> None:
    if args.points < 1:
        raise _err(f"--points {args.points} must be >= 1")
    if args.q_grid is not None and args.q_grid < 2:
        raise _err(f"--q-grid {args.q_grid} must be >= 2")
    if not (args.e_max > 0 and math.isfinite(args.e_max)):
        raise _err(f"--e-max {args.e_max} must be a finite number > 0 [m]")
    if args.cov is not None and not (args.cov >= 0 and math.isfinite(args.cov)):
        raise _err(f"--cov {args.cov} must be a finite number >= 0")
    if args.samples < 1:
        raise _err(f"--samples {args.samples} must be >= 1")
    if args.seed < 0:
        raise _err(f"--seed {args.seed} must be a non-negative integer")
    if not (args.timeout > 0 and math.isfinite(args.timeout)):
        raise _err(f"--timeout {args.timeout} must be a positive number of seconds")
    if args.poses < 0:
        raise _err(f"--poses {args.poses} must be >= 0")
    if args.zmq_url is not None and not args.open:
        raise _err("--zmq-url is only used with --open")
    if args.threshold is not None and not (0 < args.threshold <= 1):
        raise _err(f"--threshold {args.threshold} must be a probability in (0, 1]")
    if args.grid is not None and args.grid < 3:
        raise _err(f"--grid {args.grid} must be >= 3")
    layers = [x.strip() for x in args.layers.split(",") if x.strip()]
    bad = [x for x in layers if x not in LAYERS]
    if bad:
        raise _err(f"--layers {bad} are not layers; valid: {list(LAYERS)}")
    if args.compare is not None and args.color_by != "pf":
        raise _err("--compare compares p_f clouds; drop --color-by dexterity")
    if args.force and args.open:
        raise _err("--force applies to --html output, not to --open")


def _is_closed(mech) -> bool:
    """Whether ``mech`` is a closed chain (imported here: the CLI loads Pinocchio on use)."""
    from ..mechanisms.closed.mechanism import ClosedChainMechanism

    return isinstance(mech, ClosedChainMechanism)


def _html_path(args, robot_name: str) -> Path | None:
    """The page to write, checked before any computation (None with --open)."""
    from .._io import check_output_file

    if args.open:
        return None
    out = args.html if args.html is not None else Path(f"{robot_name}_view.html")
    return check_output_file(out, "--html", force=args.force)


def run(args) -> int:
    """Run ``pinclear view`` with parsed ``args``; returns the exit code."""
    from ..errors import PinclearError
    from . import cli_message

    try:
        return _run(args)
    except PinclearError as exc:
        print(f"pinclear view: error: {cli_message(exc)}", file=sys.stderr)
        return 2


def _slice_arg(text: str | None) -> tuple[int, float | None]:
    if text is None:
        return 2, None
    axis, sep, value = text.partition("=")
    if axis.strip().lower() not in ("x", "y", "z") or not sep:
        raise _err(f"--slice {text!r} must be AXIS=VALUE with AXIS x, y or z, e.g. z=0.3 [m]")
    try:
        v = float(value)
    except ValueError:
        raise _err(f"--slice {text!r}: {value!r} is not a number [m]") from None
    if not math.isfinite(v):
        raise _err(f"--slice {text!r}: the value must be finite [m]")
    return "xyz".index(axis.strip().lower()), v


def _drawing(args, mech):
    """(model, visual model, closures, pose to draw) of the mechanism."""
    import warnings

    import pinocchio as pin

    if _is_closed(mech):
        chain = mech.mechanism
        return chain.model, None, [(c.frame1, c.frame2) for c in chain.closures], mech.pose().q
    from ..mechanisms.robots import load_robot

    robot = load_robot(args.robot)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        visual = robot.visual_model()
    return robot.model, visual, [], pin.neutral(robot.model)


def _clouds(args, mech, model, say, other_mech=None):
    """The p_f cloud(s): the mechanism's, and the --compare spec's on the same poses and samples."""
    from ..viz.clouds import mechanism_cloud

    qs, estimated = None, None
    if not _is_closed(mech):
        qs = _grid(model, args.q_grid) if args.q_grid is not None else None
        if qs is None:
            qs = _random_configurations(model, args.points, args.seed)
        estimated = _check_cloud_duration(args, mech, qs)
    opts = dict(n_samples=args.samples, seed=args.seed, n=args.grid)
    say(f"computing p_f ({args.samples} samples per pose)...")
    started = time.perf_counter()
    first = mechanism_cloud(mech, qs, **opts)
    report_duration(estimated, time.perf_counter() - started, "view")  # the estimate is of this cloud
    if other_mech is None:
        return first, None
    if _is_closed(mech):
        opts["axes"] = first.field.axes
    return first, mechanism_cloud(other_mech, first.qs if qs is not None else None, **opts)


def _dexterity_scene(args, mech, model, visual, closures, q_show, scene_kw):
    from .. import viz

    if _is_closed(mech):
        raise _err("--color-by dexterity is for serial arms; closed chains are coloured by p_f")
    qs = _grid(model, args.q_grid) if args.q_grid is not None else None
    if qs is None:
        qs = _random_configurations(model, args.points, args.seed)
    scene = viz.ViewerScene(model, visual, closures=closures, **scene_kw)
    scene.show_pose(q_show)
    scene.add_cloud(
        viz.workspace_points(model, scene.frame_id, qs),
        viz.dexterity_values(model, scene.frame_id, qs),
        log_scale=False,
        label="dexterity 1/cond(J_t)",
    )
    if args.poses:
        scene.animate(qs[: args.poses])
    frame = model.frames[scene.frame_id].name
    lines = scene.legend_lines(method="dexterity", extra=f"frame {frame}, {len(qs)} poses")
    return scene, lines, []


def _pf_layers(scene, cloud, args, threshold, scale, group=None) -> None:
    axis, value = _slice_arg(args.slice)
    scene.add_cloud(cloud.points, cloud.p_f, scale=scale, group=group)
    scene.add_isosurface(cloud.field, threshold, group=group)
    scene.add_slice(cloud.field, axis=axis, value=value, scale=scale, group=group)
    scene.add_worst_pose(cloud.qs[cloud.worst], group=group)


def _saturation_note(mech, cloud, args) -> str:
    """One legend line when most poses fail at this e_max, with an e_max from the data."""
    from ..viz.clouds import saturation, suggest_e_max

    med = saturation(cloud)
    if med is None:
        return ""
    x = suggest_e_max(mech, cloud.qs, seed=args.seed)
    return (
        f"saturated: median p_f {med:.2g} > 0.5 at e_max = {args.e_max:g} m; "
        f"try --e-max {x:g} (90% quantile of the poses' median error)"
    )


def _pf_scene(args, mech, model, visual, closures, q_show, scene_kw, say, other_mech=None):
    import numpy as np

    from .. import viz
    from ..viz.clouds import default_threshold

    first, other = _clouds(args, mech, model, say, other_mech)
    both = first.p_f if other is None else np.concatenate([first.p_f, other.p_f])
    scale = viz.color_scale(
        both, log=True, label="p_f", robust=0.02, zero_color=viz.ZERO_GREY, resolution=first.floor
    )
    threshold = args.threshold
    if threshold is None:
        threshold = default_threshold(both, scale.vmin, scale.vmax)
    scene = viz.ViewerScene(model, visual, closures=closures, **scene_kw)
    scene.show_pose(q_show)
    _pf_layers(scene, first, args, threshold, scale)
    notes = view_contact.contact_notes(scene, mech, first)
    if other is not None:
        span = np.ptp(np.vstack([first.points, scene.robot.points(q_show)]), axis=0)
        scene.place_group("compare", [1.3 * max(float(span[0]), 0.05), 0.0, 0.0])
        scene.add_robot("robot", q_show, group="compare", visual_model=visual)
        _pf_layers(scene, other, args, threshold, scale, group="compare")
        name_a = args.clearances.name if args.clearances else "paper's clearances"
        notes += [
            f"left: {name_a} (max p_f {first.p_f.max():.3g}); "
            f"right, +x: {args.compare.name} (max p_f {other.p_f.max():.3g}); same poses and samples"
        ]
    note = _saturation_note(mech, first, args)
    if note:
        notes.append(note)
        say(note)
    if args.poses and not _is_closed(mech):
        scene.animate(first.qs[: args.poses])
    frame = model.frames[scene.frame_id].name
    what = "task-grid points" if _is_closed(mech) else "poses"
    method = f"Monte Carlo, {args.samples} samples/pose"
    cov = args.cov if args.cov is not None else DEFAULT_COV
    lines = scene.legend_lines(
        e_max=args.e_max, cov=cov, method=method, extra=f"frame {frame}, {len(first.qs)} {what}"
    )
    return scene, lines, notes


def _run(args) -> int:
    from ..mechanisms.load import load_mechanism

    _check_args(args)
    say = (lambda *a: None) if args.quiet else (lambda *a: print(*a, file=sys.stderr))
    mech = view_contact.loaded_mechanism(
        args, lambda spec: load_mechanism(args.robot, frame=args.frame, clearance=spec, e_max=args.e_max)
    )
    html = _html_path(args, mech.name)  # checked before any computation
    other_mech = view_contact.compare_mechanism(args, mech)
    model, visual, closures, q_show = _drawing(args, mech)
    scene_kw = dict(frame=mech.frame, robot_name=mech.name)
    if args.open:
        scene_kw.update(zmq_url=args.zmq_url, start_server=args.zmq_url is None, timeout=args.timeout)
    if args.color_by == "pf":
        scene, lines, notes = _pf_scene(
            args, mech, model, visual, closures, q_show, scene_kw, say, other_mech
        )
    else:
        scene, lines, notes = _dexterity_scene(args, mech, model, visual, closures, q_show, scene_kw)
    with scene:
        shown = {x.strip() for x in args.layers.split(",") if x.strip()}
        for path in list(scene.layers):
            layer = path.rsplit("/", 1)[-1]
            group = path.split("/")[0] if "/" in path else None
            scene.set_visible(layer, layer in shown, group=group)
        planar = len(getattr(getattr(mech, "mechanism", None), "task", (0, 1, 2))) == 2
        if planar:
            direction = (0.25, -0.7, 1.6)  # mostly from above the task plane
        elif args.compare is not None:
            direction = (0.1, -1.5, 0.7)  # across the +x offset, so the two stay apart
        else:
            direction = (1.0, -1.4, 0.9)
        scene.frame_all(direction=direction)
        if not args.open:
            scene.write_html(html, lines=lines, notes=notes)
            say(f"wrote {html} ({scene.scale.describe()})")
            return 0
        from .view_live import serve

        return serve(scene, lines, notes, say)
