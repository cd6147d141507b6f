"""``pinclear pf``: the failure probability at one pose."""

from __future__ import annotations

import argparse
import math
import time
from typing import Any

from ..errors import InvalidParameterError
from ..mechanisms import load_mechanism
from ..reliability import METHODS, ReliabilityResult, estimate, method_options
from .common import (
    add_clearance_args,
    add_contact_args,
    add_limits_arg,
    add_model_arg,
    add_output_args,
    check_method_for_model,
    clearance_from_args,
    contact_from_args,
    float_type,
    int_type,
    option,
    parse_floats,
    print_json,
    progress_enabled,
    working,
)
from .duration import add_yes_arg, check_duration, report_duration

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    p = sub.add_parser(
        "pf",
        help="failure probability p_f = P(e_T > e_max) at one pose",
        description="Kinematic failure probability of a manipulator with joint clearances at "
        "configuration q. URDF_OR_NAME is a URDF file or a robot name (paper_3r, ur5, panda, any "
        "example-robot-data URDF stem; closed chains: paper_5r, paper_cpm or a URDF with a "
        "<stem>.mechanism.toml sidecar).",
    )
    p.add_argument(
        "target",
        metavar="URDF_OR_NAME",
        help="a .urdf file or a robot name (list them with `pinclear robots`)",
    )
    p.add_argument(
        "--frame", help="end-effector frame name (default: the robot's usual one, see `pinclear robots`)"
    )
    p.add_argument(
        "--q",
        required=True,
        metavar="Q1,Q2,...",
        help="configuration, comma-separated, one value per joint [rad for revolute, m for "
        "prismatic]; for closed chains the active joint values. Negative values work without "
        "'=': --q -0.2,-1.2",
    )
    add_limits_arg(p)
    add_clearance_args(p)
    p.add_argument(
        "--method",
        default=None,
        choices=list(METHODS),
        help="mc (default with --model linear), form, sorm, is (importance sampling), exact "
        "(conditional); mc-cv (default with --model nonlinear: the linear model as a control variate)",
    )
    add_model_arg(p)
    group = p.add_mutually_exclusive_group()
    group.add_argument(
        "--samples",
        type=int_type(1),
        default=None,
        metavar="N",
        help="fixed number of samples (a count, e.g. 100000 or 1e6; default: mc 100000, the other "
        "sampling methods until --target-cov 0.01); above about one hour of work (estimated by a "
        "short pilot) it needs --yes",
    )
    group.add_argument(
        "--target-cov",
        type=float_type(positive=True, below_one=True),
        default=None,
        metavar="C",
        help="sample until the estimate's coefficient of variation is at most C (0 < C < 1)",
    )
    p.add_argument(
        "--max-samples",
        type=int_type(1),
        default=None,
        metavar="N",
        help="cap for --target-cov runs, a count (default: mc 1e7, is 2e6, exact 2^20, mc-cv 4e6)",
    )
    p.add_argument(
        "--seed", type=int_type(0), default=0, metavar="S", help="random seed, an integer >= 0 (default 0)"
    )
    p.add_argument(
        "--rule",
        choices=["closure", "paper"],
        default=None,
        help="closed chains only: error propagation rule (CONVENTIONS 6; default closure)",
    )
    add_contact_args(p)
    add_yes_arg(p)
    add_output_args(p)
    p.set_defaults(run=run)


def _limit_state(args: argparse.Namespace, spec):
    """The limit state at the pose the options describe (serial arm or closed chain)."""
    q = parse_floats(args.q, "--q")
    mech = load_mechanism(
        args.target,
        frame=args.frame,
        clearance=spec,
        e_max=option(args, "e_max"),
        component=option(args, "component"),
        rule=args.rule,
    )
    pose = mech.pose(q, allow_outside_limits=args.allow_outside_limits)
    return mech, pose, q


def _nonlinear_or_none(mech, q):
    """The exact limit state at ``q``, or None where there is none (rule "paper")."""
    from ..mechanisms.nonlinear import nonlinear_limit_state

    try:
        return nonlinear_limit_state(mech, q)
    except InvalidParameterError:
        return None


def _estimate(args, mech, pose, options, load=None) -> ReliabilityResult:
    """The estimate under ``--model``; a linear result carries the linearisation check."""
    from ..reliability.linearisation import with_linearisation_check

    if load is not None:
        from ..loads import LoadedMechanism

        ls = LoadedMechanism(mech, load).limit_state_at(pose.q, args.model)
        return estimate(ls, args.method, **options)
    if args.model == "nonlinear":
        from ..mechanisms.nonlinear import nonlinear_limit_state

        return estimate(nonlinear_limit_state(mech, pose.q), args.method, **options)
    res = estimate(mech.limit_state_at(pose.q), args.method, **options)
    if "exact_reason" in res.extras:  # answered exactly: nothing for a check to see
        return res
    paired = _nonlinear_or_none(mech, pose.q)
    if paired is None:
        return res
    return with_linearisation_check(res, paired, remedy="rerun with --model nonlinear --method mc-cv")


#: CLI flag -> the common option name every sampling method takes for it.
_FLAG_OPTIONS = {"--samples": "n_samples", "--target-cov": "target_cov", "--max-samples": "max_samples"}


def _method_options(args: argparse.Namespace) -> dict:
    """The method options the flags ask for, checked against the method registry."""
    given = {"--samples": args.samples, "--target-cov": args.target_cov, "--max-samples": args.max_samples}
    for flag in ("--samples", "--max-samples"):
        value = given[flag]
        if value is not None and value < 1:
            raise InvalidParameterError(f"{flag} {value} must be a positive integer")
    if args.target_cov is not None and not 0.0 < args.target_cov < 1.0:
        raise InvalidParameterError(f"--target-cov {args.target_cov} must be in (0, 1)")
    if args.seed < 0:
        raise InvalidParameterError(f"--seed {args.seed} must be a non-negative integer")
    if args.max_samples is not None and args.target_cov is None:
        raise InvalidParameterError(
            "--max-samples caps a --target-cov run; give --target-cov too, or --samples alone"
        )
    accepted = method_options(args.method)
    options = {}
    for flag, value in given.items():
        if value is None:
            continue
        if not METHODS[args.method].sampling:
            takers = sorted(m for m, info in METHODS.items() if info.sampling)
            raise InvalidParameterError(
                f"{flag} does not apply to method {args.method!r} (an approximation with no "
                f"samples); methods that take it: {takers}"
            )
        options[_FLAG_OPTIONS[flag]] = value
    if "seed" in accepted:
        options["seed"] = args.seed
    if "progress" in accepted and progress_enabled(args):
        options["progress"] = _ProgressBar()
    return options


class _ProgressBar:
    """``progress(done, total)`` callback drawing a tqdm bar on stderr."""

    def __init__(self) -> None:
        self._bar: Any = None

    def __call__(self, done: int, total: int) -> None:
        if self._bar is None:
            from tqdm import tqdm

            self._bar = tqdm(total=total, unit="sample", unit_scale=True, leave=False)
        self._bar.update(done - self._bar.n)
        if done >= total:
            self.close()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None


def _fmt(x: float | None) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    return f"{x:.4g}"


def _summary(res: ReliabilityResult, info: dict, q, spec) -> str:
    where = info.get("robot") or info.get("mechanism", "")
    frame = info.get("frame") or info.get("ee_frame")
    if frame:
        where += f", frame {frame!r}"
    if info.get("rule"):
        where += f", closed chain ({info['rule']} rule)"
    lines = [f"pinclear pf: {where}, q = {q}"]
    how = f"{res.method}"
    if res.n_samples:
        how += f" ({res.n_samples} samples"
        how += f", seed {res.seed})" if res.seed is not None else ")"
    elif res.n_evaluations:
        how += f" ({res.n_evaluations} limit-state evaluations)"
    lines.append(f"  method      {how}, {res.seconds:.3g} s, {info.get('model', 'linear')} error model")
    if res.extras.get("bound") == "upper":
        pf = f"<= {_fmt(res.p_f)}  (upper bound: p_f <= 10^{res.extras['log10_p_f_upper_bound']:.1f})"
    elif res.std_error is not None:
        pf = f"{_fmt(res.p_f)} +/- {_fmt(res.std_error)}"
        if res.ci95 is not None:
            pf += f"  (95% CI {_fmt(res.ci95[0])} .. {_fmt(res.ci95[1])})"
    else:
        pf = f"{_fmt(res.p_f)}  (approximation, no error bar)"
    lines.append(f"  p_f         {pf}")
    if res.beta is not None:
        lines.append(f"  beta        {_fmt(res.beta)}")
    if res.design_points:
        lines.append(
            f"  design pts  {len(res.design_points)} (betas "
            + ", ".join(_fmt(d.beta) for d in res.design_points[:6])
            + ")"
        )
    unit = "m" if res.component == "translation" else "rad"
    covs = sorted({spec.default.cov, *(j.cov for j in spec.joints.values())})
    lines.append(
        f"  e_max       {res.e_max:g} {unit} ({res.component} error), cov "
        + ", ".join(f"{c:.4g}" for c in covs)
    )
    if info.get("near_singular"):
        lines.append("  WARNING     the pose is near a singularity: errors grow without bound there")
    if res.extras.get("exact_reason"):
        lines.append(f"  exact       {res.extras['exact_reason']}")
    check = res.diagnostics.details.get("linearisation")
    if check and check.get("verdict") == "passed":  # a failed or inconclusive one is a warning
        lines.append(f"  check       {check['message']}")
    for w in (*info.get("warnings", ()), *res.diagnostics.warnings):
        lines.append(f"  warning     {w}")
    if not res.diagnostics.trusted:
        lines.append("  TRUST       this estimate should not be trusted (see warnings)")
    return "\n".join(lines)


def _check_duration(ls, method: str, options: dict, *, yes: bool, flag: str) -> float | None:
    """The shared pilot (:func:`pinclear.cli.duration.check_duration`) on one pose."""
    n = options.get("n_samples") or options.get("max_samples")
    if not n or not METHODS[method].sampling:
        return None
    pilot_options = {k: v for k, v in options.items() if k not in ("progress", "target_cov", "max_samples")}

    def pilot(p: int, s: int):
        return estimate(ls, method, **{**pilot_options, "n_samples": s})

    return check_duration(
        pilot,
        poses=1,
        samples=n,
        yes=yes,
        command="pf",
        flag=flag,
        hint="ask for fewer samples (or --target-cov)",
    )


def run(args: argparse.Namespace) -> int:
    if args.method is None:
        from ..limit_state import LIMIT_STATE_TYPES
        from ..reliability import default_method

        args.method = default_method(LIMIT_STATE_TYPES[args.model])
    check_method_for_model(args.method, args.model)
    spec, load = contact_from_args(args, clearance_from_args(args))
    options = _method_options(args)
    mech, pose, q = _limit_state(args, spec)
    info = dict(pose.info)
    info["model"] = args.model
    if load is not None:
        from ..loads import LoadedMechanism

        loaded_ls = LoadedMechanism(mech, load).limit_state_at(pose.q)
        info.update(contact="loaded", load=load.to_dict(), lightly_loaded=loaded_ls.light)
        info.setdefault("warnings", [])
        info["warnings"] = [
            *info["warnings"],
            *(f"lightly loaded (random direction): {j} {c}" for j, c in loaded_ls.light.items()),
        ]
    estimated = None
    if args.model == "linear":
        estimated = _check_duration(
            loaded_ls if load is not None else mech.limit_state_at(pose.q),
            args.method,
            options,
            yes=args.yes,
            flag="--max-samples" if args.max_samples else "--samples",
        )
    started = time.perf_counter()
    try:
        if "progress" in options:  # the method draws its own bar
            res = _estimate(args, mech, pose, options, load)
        else:
            with working(args, f"pf ({args.method})"):
                res = _estimate(args, mech, pose, options, load)
    finally:
        if isinstance(options.get("progress"), _ProgressBar):
            options["progress"].close()
    report_duration(estimated, time.perf_counter() - started, "pf")
    if args.json:
        from .output import result_document

        body = res.to_dict()
        body.update({k: v for k, v in info.items() if k not in body})
        body["q_given"] = q
        print_json(result_document("pf", body, robot=mech.name, frame=mech.frame, clearance=spec.to_dict()))
    else:
        print(_summary(res, info, q, spec))
    return 0
