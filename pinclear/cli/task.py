"""``pinclear task``: the probability that a path fails at any of its poses.

The trajectory CSV has one pose per row: joint values [rad, m] under a header naming
the joints, or without a header one column per joint in model order, or task-space
points under the header ``x,y,z`` [m] (solved by inverse kinematics); a ``time`` column
[s] gives the joint velocities and accelerations that load the joints under ``--contact
loaded`` (second-order finite differences). ``--assumption
fixed`` (default): the clearance parameters are drawn once for the whole task;
``independent``: drawn anew at each pose (``1 - prod(1 - p_i)``).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from ..errors import InvalidParameterError
from . import shared
from .common import (
    add_robot_args,
    int_type,
    open_execution,
    with_loads,
    working,
)
from .duration import check_duration, report_duration, workers_of

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    p = shared.command_parser(
        sub, "task", "probability that the error exceeds e_max at any pose of a trajectory", __doc__
    )
    add_robot_args(p)
    p.add_argument(
        "--trajectory",
        type=Path,
        required=True,
        metavar="FILE.csv",
        help="the path, one pose per row (joint values [rad, m], or x,y,z [m] under that header)",
    )
    shared.add_arm_model_args(p)
    p.add_argument(
        "--assumption",
        choices=["fixed", "independent"],
        default="fixed",
        help="the reported p_f: fixed (clearances drawn once for the whole task; default) or "
        "independent (drawn anew at each pose); both are computed",
    )
    p.add_argument(
        "--samples",
        type=int_type(1),
        metavar="N",
        default=100_000,
        help="samples shared by all poses (default 100000)",
    )
    p.add_argument(
        "--fixed-method",
        choices=["auto", "mc", "is"],
        default="auto",
        help="fixed assumption: Monte Carlo, importance sampling of the union, or auto "
        "(importance sampling when MC sees fewer than 100 failures; default)",
    )
    p.add_argument(
        "--is-samples",
        type=int_type(2),
        metavar="N",
        default=20_000,
        help="importance samples of the union (default 20000)",
    )
    p.add_argument("--seed", type=int_type(0), metavar="S", default=0, help="random seed, >= 0 (default 0)")
    shared.add_plot_args(p, "write the per-pose p_f along the path (PNG); an existing file needs --force")
    shared.add_run_args(p, run)


def plot_task(path, r, *, robot: str, kind: str) -> Path:
    """Per-pose ``p_f`` along the path with its error band, the worst pose, both
    assumptions' task ``p_f`` and the bounds."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .._io import save_figure

    x = np.arange(r.n_poses)
    fig, ax = plt.subplots(figsize=(8, 4), dpi=110)
    p, se = r.per_pose_pf, r.per_pose_std_error
    ax.plot(x, p, "-", color="tab:blue", label="per-pose p_f")
    ax.fill_between(x, np.maximum(p - 2 * se, 0), p + 2 * se, color="tab:blue", alpha=0.2, label="+/- 2 s.e.")
    ax.plot(
        [r.worst_pose],
        [p[r.worst_pose]],
        "v",
        color="tab:red",
        label=f"worst pose (index {r.worst_pose}, from 0)",
    )
    ax.axhline(r.p_f_fixed, color="tab:green", label=f"task, fixed: {r.p_f_fixed:.3g}")
    ax.axhline(
        r.p_f_independent, color="tab:orange", ls="--", label=f"task, independent: {r.p_f_independent:.3g}"
    )
    ax.axhspan(r.bounds[0], r.bounds[1], color="gray", alpha=0.1, label="bounds max p_i .. sum p_i")
    _jump_markers(ax, r)
    ax.set_xlabel(f"pose index, from 0 ({kind})")
    ax.set_ylabel("P(e_T > e_max)")
    positive = p[p > 0]
    ax.set_yscale("log")
    ax.set_ylim(positive.min() / 3 if positive.size else 1.0 / r.n_samples, 1.5)
    ax.legend(fontsize=7, loc="best")
    ax.set_title(
        f"{robot}: task of {r.n_poses} pose{'s' if r.n_poses != 1 else ''}, "
        + (
            f"MC on shared samples ({r.n_samples} samples)\n"
            if r.fixed_method == "mc"
            else f"importance sampling of the union ({r.is_samples} samples)\n"
        )
        + f"e_max = {r.e_max:g} m, cov = {r.cov[0]:.3g}, reported assumption: {r.assumption}",
        fontsize=9,
    )
    fig.tight_layout()
    out = save_figure(fig, path, dpi=fig.dpi)
    plt.close(fig)
    return out


def _jump_markers(ax, r) -> None:
    """Loaded contact: each discontinuity as a marker at its place on the path parameter
    (pose index + crossing fraction), its jump [m or rad] on a second axis."""
    disc = r.discontinuities
    if disc is None or not len(disc):
        return
    x = [d.index[0] + d.fraction * (d.index[1] - d.index[0]) for d in disc.items]
    y = [d.jump_norm for d in disc.items]
    for xi in x:
        ax.axvline(xi, color="tab:purple", lw=0.6, alpha=0.4)
    ax2 = ax.twinx()
    ax2.plot(x, y, "x", color="tab:purple", label=f"contact flips ({len(x)}): error jump")
    ax2.set_ylim(0.0, 1.15 * max(y) if max(y) > 0 else 1.0)
    ax2.set_ylabel("error jump at a contact flip [m]", color="tab:purple")
    ax2.legend(fontsize=7, loc="lower right")


def _check_duration(args, mech, qs) -> float | None:
    """The timed pilot of ``task_reliability`` on the trajectory's first poses."""
    from ..decisions import task_reliability

    def pilot(p: int, s: int):
        return task_reliability(
            mech,
            qs[:p],
            assumption=args.assumption,
            n_samples=s,
            seed=args.seed,
            fixed_method="mc",
            allow_outside_limits=args.allow_outside_limits,
        )

    hint = "ask for fewer samples or a shorter trajectory"
    return check_duration(
        pilot,
        poses=len(qs),
        samples=args.samples,
        yes=args.yes,
        command="task",
        hint=hint,
        shared=True,  # the poses share their samples
        workers=workers_of(args),  # chunks of samples on --workers
    )


def run(args: argparse.Namespace) -> int:
    from .._io import check_output_file
    from ..decisions import read_trajectory, task_reliability
    from ..decisions.task import read_times

    check_output_file(args.plot, "--plot", force=args.force)  # before any work

    if args.samples < 1:
        raise InvalidParameterError(f"--samples {args.samples} must be a positive integer")
    if args.is_samples < 2:
        raise InvalidParameterError(f"--is-samples {args.is_samples} must be an integer >= 2")
    if args.seed < 0:
        raise InvalidParameterError(f"--seed {args.seed} must be a non-negative integer")
    spec, load, mech = shared.arm_mechanism(args)
    mech = with_loads(mech, load)
    qs, kind = read_trajectory(args.trajectory, mech, allow_outside_limits=args.allow_outside_limits)
    times = read_times(args.trajectory)
    if load is not None and args.fixed_method == "is":
        raise InvalidParameterError("--fixed-method is takes the random contact model only; use mc or auto")
    estimated, started = _check_duration(args, mech, qs), time.perf_counter()
    with open_execution(args, desc="sample chunks") as execution, working(args, "task"):
        r = task_reliability(
            mech,
            qs,
            assumption=args.assumption,
            n_samples=args.samples,
            seed=args.seed,
            fixed_method=args.fixed_method,
            is_samples=args.is_samples,
            execution=execution,
            times=times,
            allow_outside_limits=args.allow_outside_limits,
        )
    report_duration(estimated, time.perf_counter() - started, "task")
    if args.plot is not None:
        plot_task(args.plot, r, robot=mech.name, kind=kind)
    if args.json:
        shared.print_result(
            "task", {**r.to_dict(), "trajectory_kind": kind, "trajectory": str(args.trajectory)}, mech, spec
        )
        return 0
    print(
        f"pinclear task: {mech.name}, frame {mech.frame!r}, {r.n_poses} pose{'s' if r.n_poses != 1 else ''} "
        f"({kind}) from {args.trajectory}"
    )
    print(f"  samples     {r.n_samples} shared by every pose (seed {r.seed}), {r.seconds:.3g} s")
    print(f"  p_f         {r.p_f:.4g} +/- {r.std_error:.2g}  (assumption {r.assumption})")
    how = "Monte Carlo" if r.fixed_method == "mc" else f"importance sampling, {r.is_samples} samples"
    print(f"  fixed       {r.p_f_fixed:.4g} +/- {r.std_error_fixed:.2g}  ({how})")
    print(f"  independent {r.p_f_independent:.4g} +/- {r.std_error_independent:.2g}")
    print(
        f"  worst pose  index {r.worst_pose} counted from 0 (pose {r.worst_pose + 1} of {r.n_poses}), "
        f"p_f {r.per_pose_pf[r.worst_pose]:.4g}"
    )
    print(f"  bounds      {r.bounds[0]:.4g} <= P_fixed <= {r.bounds[1]:.4g}")
    if r.discontinuities is not None:
        disc = r.discontinuities
        unit = "m" if disc.component == "translation" else "rad"
        print(
            f"  contact     loaded, {len(disc)} contact flips along the path"
            + (" (time column)" if times is not None else "")
        )
        for d in disc.items:
            print(
                f"  flip        poses {d.index[0]}-{d.index[1]} (at {d.fraction:.2f}), {d.joint} "
                f"{d.component}, error jump {d.jump_norm:.3g} {unit}"
            )
    for w in r.warnings:  # the library names its parameter, the CLI its flag
        print(f"  warning     {w.replace('give more is_samples', 'give more --is-samples')}")
    return 0
