"""How long a request would run: a timed pilot of the real computation, extrapolated.

Every command that takes a sample count over many poses (``pf``, ``gri``, ``sweep``,
``view``, ``task``, ``sensitivity``, ``paper``) times a small pilot of its own computation (a
few poses at two sample counts) and extrapolates linearly in poses x samples (``paper``
sums its parts' estimates: :mod:`pinclear.paper.studies.staged`). A run estimated
over :data:`CONFIRM_SECONDS` is refused unless ``--yes``; one over
:data:`ANNOUNCE_SECONDS` is announced on stderr.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable

import numpy as np

from ..errors import InvalidParameterError, PinclearError

__all__ = [
    "ANNOUNCE_SECONDS",
    "CONFIRM_SECONDS",
    "PILOT_FROM",
    "PILOT_POSES",
    "PILOT_SAMPLES",
    "add_yes_arg",
    "batched_estimate",
    "check_duration",
    "confirm_duration",
    "format_duration",
    "gri_pilot",
    "pilot_estimate",
    "plural",
    "time_pilot",
]

#: Samples per pose of the pilot (it also runs at 4 times this), and poses it covers.
PILOT_SAMPLES = 5_000
PILOT_POSES = 4
#: Samples of the untimed warm-up call that precedes the timed pilot.
WARM_UP_SAMPLES = 16
#: Request size (poses x samples) from which a pilot is worth running.
PILOT_FROM = 100 * PILOT_SAMPLES
#: Estimated seconds above which a run needs --yes, and above which it is announced.
CONFIRM_SECONDS = 3600.0
ANNOUNCE_SECONDS = 60.0


def add_yes_arg(p) -> None:
    """``--yes``: run even when the pilot estimates over an hour."""
    p.add_argument(
        "--yes",
        action="store_true",
        help="run even when a short timed pilot estimates the request at over an hour",
    )


def format_duration(seconds: float) -> str:
    """``5400`` -> ``"90 min"``."""
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    if seconds < 2 * 86400:
        return f"{seconds / 3600:.1f} h"
    return f"{seconds / 86400:.1f} days"


def time_pilot(pilot: Callable[[int, int], object], poses: int, samples: int) -> float:
    """Seconds ``pilot(poses, samples)`` takes (tests replace this to fake timings)."""
    start = time.perf_counter()
    pilot(poses, samples)
    return time.perf_counter() - start


def pilot_estimate(
    pilot: Callable[[int, int], object], *, poses: int, samples: int, pilot_poses: int = PILOT_POSES
) -> tuple[float, int, int]:
    """``(seconds, p, s)``: ``pilot`` timed on ``p`` poses at two sample counts (the larger
    is ``s``), extrapolated linearly to ``poses`` x ``samples``.

    A first untimed call on one pose at a few samples pays the one-time costs (imports,
    caches) that a linear extrapolation would otherwise multiply by ``poses / p``.

    Raises:
        PinclearError: whatever the pilot raised.
    """
    p = min(pilot_poses, poses)
    s1 = min(PILOT_SAMPLES, samples)
    s2 = min(4 * s1, samples)
    pilot(1, min(WARM_UP_SAMPLES, s1))
    t1 = time_pilot(pilot, p, s1)
    t2 = time_pilot(pilot, p, s2) if s2 > s1 else t1
    # the slope in samples leaves the fixed per-pose overhead out of the per-sample cost
    per_sample = max(t2 - t1, 0.25 * t2) / (s2 - s1) if s2 > s1 else 0.0
    return (t1 + per_sample * (samples - s1)) * poses / p, p, s2


def batched_estimate(
    pilot: Callable[[int, int], object], *, poses: int, samples: int, calls: int = 1
) -> tuple[float, int, int]:
    """``(seconds, p, s)`` of ``calls`` calls of a computation over ``poses / calls`` poses
    each, from a pilot timed at two pose counts and two sample counts (the larger: ``p``, ``s``).

    A batched computation shares work between the poses of one call (common random
    numbers: the samples are drawn once per call), so its cost is not proportional to the
    poses: the pilot fits ``t(p, s) = a + b p + c s + d p s`` through its four timings
    (coefficients clipped at 0 against timing noise) and evaluates it at the real call.

    Raises:
        PinclearError: whatever the pilot raised.
    """
    batch = max(1, round(poses / max(1, calls)))
    p1 = min(PILOT_POSES, batch)
    p2 = min(4 * p1, batch)
    s1 = min(PILOT_SAMPLES, samples)
    s2 = min(4 * s1, samples)
    pilot(1, min(WARM_UP_SAMPLES, s1))
    # the faster of two timings: a machine shared with other jobs only ever adds time
    t = {
        (p, s): min(time_pilot(pilot, p, s), time_pilot(pilot, p, s))
        for p in dict.fromkeys((p1, p2))
        for s in dict.fromkeys((s1, s2))
    }
    dp, ds = p2 - p1, s2 - s1
    d = max(0.0, (t[p2, s2] - t[p2, s1] - t[p1, s2] + t[p1, s1]) / (dp * ds)) if dp and ds else 0.0
    c = max(0.0, (t[p1, s2] - t[p1, s1]) / ds - d * p1) if ds else 0.0
    b = max(0.0, (t[p2, s1] - t[p1, s1]) / dp - d * s1) if dp else 0.0
    a = max(0.0, t[p1, s1] - b * p1 - c * s1 - d * p1 * s1)
    per_call = a + b * batch + c * samples + d * batch * samples
    return per_call * poses / batch, p2, s2


def confirm_duration(seconds: float, *, yes: bool, command: str, request: str, pilot: str, hint: str) -> None:
    """Refuse ``seconds`` over :data:`CONFIRM_SECONDS` without ``yes``; announce it on stderr
    when over :data:`ANNOUNCE_SECONDS`.

    Args:
        seconds: The estimate.
        yes: The user's ``--yes``.
        command: The command's name (``"gri"``, ``"paper 5r"``).
        request: What was asked for (``"with --samples 100 over 24 poses"``).
        pilot: What the pilot ran (``"4 poses x 20000 samples"``).
        hint: What to change besides ``--yes``.

    Raises:
        InvalidParameterError: over an hour without ``yes``.
    """
    if seconds > CONFIRM_SECONDS and not yes:
        raise InvalidParameterError(
            f"{command} {request} would take about {format_duration(seconds)} (from a timed pilot); "
            f"pass --yes to run it anyway, or {hint}"
        )
    if seconds > ANNOUNCE_SECONDS:
        print(
            f"pinclear {command}: estimated time {format_duration(seconds)} (pilot of {pilot})",
            file=sys.stderr,
        )


def plural(n: int, word: str) -> str:
    """``plural(1, "pose")`` -> ``"1 pose"``, ``plural(4, "pose")`` -> ``"4 poses"``."""
    return f"{n} {word}{'s' if n != 1 else ''}"


def check_duration(
    pilot: Callable[[int, int], object],
    *,
    poses: int,
    samples: int | None,
    yes: bool,
    command: str,
    flag: str = "--samples",
    hint: str = "ask for fewer samples",
) -> float | None:
    """Time ``pilot(p, s)`` (the real computation on ``p`` poses, ``s`` samples each) and
    extrapolate to ``poses`` x ``samples``.

    Args:
        pilot: Runs the computation on its first ``p`` poses with ``s`` samples per pose.
        poses: Poses of the whole request (designs x poses for a sweep).
        samples: Samples per pose of the request (None: the method takes none, no pilot).
        yes: The user's ``--yes``.
        command: The command's name, for messages.
        flag: The option that sets the sample count.
        hint: What to change besides ``--yes``.

    Returns:
        The estimated seconds, or None when no pilot ran (a small request, or the pilot
        itself failed: the real run then reports the error).

    Raises:
        InvalidParameterError: estimated over :data:`CONFIRM_SECONDS` without ``yes``.
    """
    if not samples or poses < 1 or poses * samples < PILOT_FROM:
        return None
    try:
        seconds, p, s2 = pilot_estimate(pilot, poses=poses, samples=samples)
    except PinclearError:
        return None
    confirm_duration(
        seconds,
        yes=yes,
        command=command,
        request=f"with {flag} {samples} over {plural(poses, 'pose')}",
        pilot=f"{plural(p, 'pose')} x {s2} samples",
        hint=hint,
    )
    return seconds


def _quadrature(mechanism, region):
    """The region's quadrature before any inverse kinematics (as ``workspace_gri`` builds it)."""
    from ..workspace.regions import Quadrature

    if isinstance(region, Quadrature):
        return region
    if getattr(region, "space", "task") == "joint":
        model = mechanism.model
        return region.quadrature(model=model, data=model.createData(), frame=mechanism.frame)
    return region.quadrature()


def gri_pilot(mechanism, region, run: Callable) -> tuple[int, Callable[[int, int], object]]:
    """``(poses, pilot)`` of a computation over a region's poses.

    ``run(mechanism, quadrature, s)`` is the real computation on a quadrature (e.g.
    ``workspace_gri``); the pilot runs it on the region's first ``p`` poses.
    """
    from ..workspace.regions import Quadrature

    try:
        quad = _quadrature(mechanism, region)
    except (PinclearError, AttributeError):
        return 0, lambda p, s: None
    n = int(np.asarray(quad.weights).size)

    def pilot(p: int, s: int):
        cut = {
            name: None if getattr(quad, name) is None else np.asarray(getattr(quad, name))[:p]
            for name in ("points", "configurations")
        }
        sub = Quadrature(weights=np.ones(p), label=f"pilot of {p} poses", **cut)
        return run(mechanism, sub, s)

    return n, pilot
