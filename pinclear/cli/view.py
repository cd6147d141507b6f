"""``pinclear view``: a robot and its workspace cloud coloured by p_f or dexterity.

Examples::

    pinclear view paper_3r --color-by dexterity --html view.html
    pinclear view ur5 --frame tool0 --points 500 --e-max 1e-3 --html ur5.html
    pinclear view ur5 --open            # live, in a meshcat server pinclear starts
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from .common import float_type, int_type

__all__ = ["add_parser", "run"]

DEFAULT_COV = 1.0 / 3.0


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
    p.add_argument(
        "--points",
        type=int_type(),
        default=300,
        metavar="N",
        help="number of random configurations in the cloud (default 300)",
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
        help="Monte Carlo samples per pose (a count)",
    )
    p.add_argument("--seed", type=int_type(), default=0, metavar="S", help="random seed, >= 0 (default 0)")
    p.add_argument(
        "--timeout", type=float_type(), default=10.0, metavar="S", help="seconds to wait for a meshcat server"
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar or messages")
    p.set_defaults(run=run)
    return p


def _grid(model, k: int):
    import numpy as np

    if model.nq != model.nv:
        raise _err(f"--q-grid needs a model with nq == nv; this one has nq={model.nq}, nv={model.nv}")
    lo = np.array(model.lowerPositionLimit, dtype=float)
    hi = np.array(model.upperPositionLimit, dtype=float)
    bad = ~np.isfinite(lo) | ~np.isfinite(hi) | (hi - lo > 2 * math.pi)
    lo[bad], hi[bad] = -math.pi, math.pi
    if k**model.nq > 200_000:
        raise _err(f"--q-grid {k} gives {k}**{model.nq} = {k**model.nq} points; keep it <= 200000")
    axes = [np.linspace(a, b, k) for a, b in zip(lo, hi, strict=True)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, model.nq)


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
    if args.force and args.open:
        raise _err("--force applies to --html output, not to --open")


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

    try:
        return _run(args)
    except PinclearError as exc:
        print(f"pinclear view: error: {exc}", file=sys.stderr)
        return 2


def _run(args) -> int:
    from .. import viz
    from ..mechanisms.robots import load_robot

    _check_args(args)
    say = (lambda *a: None) if args.quiet else (lambda *a: print(*a, file=sys.stderr))
    robot = load_robot(args.robot)
    model = robot.model
    frame = args.frame if args.frame is not None else robot.default_frame
    fid = viz.resolve_frame(model, frame)
    frame_name = model.frames[fid].name
    html = _html_path(args, robot.name)  # checked before any computation
    if args.q_grid is not None:
        qs = _grid(model, args.q_grid)
    else:
        qs = viz.sample_configurations(model, args.points, seed=args.seed)
    points = viz.workspace_points(model, fid, qs)
    progress = (not args.quiet) and sys.stderr.isatty()
    cov = args.cov if args.cov is not None else DEFAULT_COV
    if args.color_by == "pf":
        say(f"computing p_f at {len(qs)} poses ({args.samples} samples each)...")
        values = viz.cloud_values(
            model,
            fid,
            qs,
            color_by="pf",
            e_max=args.e_max,
            cov=args.cov,
            n_samples=args.samples,
            seed=args.seed,
            progress=progress,
        )
        label, log_scale = "p_f", True
        method = f"Monte Carlo, {args.samples} samples/pose"
    else:
        values = viz.dexterity_values(model, fid, qs)
        label, log_scale, method = "dexterity 1/cond(J_t)", False, "dexterity"
    poses = qs[: args.poses] if args.poses else None
    e_max = args.e_max if args.color_by == "pf" else None
    cov_shown = cov if args.color_by == "pf" else None
    extra = f"frame {frame_name}, {len(qs)} poses"
    scene_kw = dict(frame=fid, robot_name=robot.name)
    if args.open:
        scene_kw.update(zmq_url=args.zmq_url, start_server=args.zmq_url is None, timeout=args.timeout)
    with viz.ViewerScene(model, robot.visual_model(), **scene_kw) as scene:
        scene.add_cloud(points, values, log_scale=log_scale, label=label)
        if poses is not None:
            scene.animate(poses)
        scene.frame_all()
        lines = scene.legend_lines(e_max=e_max, cov=cov_shown, method=method, extra=extra)
        if not args.open:
            scene.write_html(html, lines=lines)
            say(f"wrote {html} ({scene.scale.describe()})")
            return 0
        import signal
        import webbrowser

        def _stop(signum, frame):
            raise SystemExit(0)

        # stop cleanly (server ended) on SIGTERM too; installed before the URL is announced
        # so a caller that reacts to the announcement cannot race it (main thread only)
        try:
            previous = signal.signal(signal.SIGTERM, _stop)
        except ValueError:
            previous = None
        try:
            print(f"meshcat viewer: {scene.web_url} (Ctrl-C to stop)", file=sys.stderr)
            for line in lines + [scene.scale.describe()]:
                say("  " + line)
            try:
                webbrowser.open(scene.web_url, new=2)
            except Exception:  # noqa: BLE001 - a missing browser is not an error here
                pass
            if sys.stdin is not None and sys.stdin.isatty():
                input("press Enter to stop the viewer... ")
            else:
                import time

                while True:
                    time.sleep(3600)
        except (KeyboardInterrupt, EOFError):
            pass
        finally:
            if previous is not None:
                signal.signal(signal.SIGTERM, previous)
        return 0
