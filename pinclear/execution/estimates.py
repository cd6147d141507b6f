"""How long a request would run: a timed pilot of the real computation, extrapolated.

Where the poses of a call share their samples (Monte Carlo on the batched kernel) the
pilot fits ``a + b p + c s + d p s`` per call (:func:`batched_estimate`), times the calls
(designs, chunks), over the workers; pose-by-pose methods extrapolate in proportion to
poses x samples (:func:`pilot_estimate`). A run estimated over :data:`CONFIRM_SECONDS` is
refused unless confirmed; one over :data:`ANNOUNCE_SECONDS` is announced on stderr
(:func:`check_duration`). After the run, one that took over :data:`ESTIMATE_FACTOR`
times more or less than its estimate is reported on stderr (:func:`report_duration`).
Measured estimates against real runs: ``docs/parallel.md`` ("Estimated time"). The
command line adds ``--yes`` (:mod:`pinclear.cli.duration`).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable

from ..errors import InvalidParameterError, PinclearError

__all__ = [
    "ANNOUNCE_SECONDS",
    "CONFIRM_SECONDS",
    "ESTIMATE_FACTOR",
    "PILOT_FROM",
    "PILOT_POSES",
    "PILOT_SAMPLES",
    "SHARED_PILOT_POSES",
    "batched_estimate",
    "check_duration",
    "confirm_duration",
    "format_duration",
    "pilot_estimate",
    "plural",
    "report_duration",
    "time_pilot",
]

#: Samples per pose of the pilot (it also runs at 4 times this), and poses it covers.
PILOT_SAMPLES = 5_000
PILOT_POSES = 4
#: Pose counts of the pilot of a computation whose poses share their samples: enough
#: poses that the batched kernel's per-pose work shows above its per-sample work.
SHARED_PILOT_POSES = (16, 256)
#: Seconds of the proportional bound above which a batched pilot adds its larger timings.
REFINE_SECONDS = 20.0
#: Seconds the larger timing is allowed (it is repeated 3 times).
REFINE_TIMING = 1.0
#: Samples of the untimed warm-up call that precedes the timed pilot.
WARM_UP_SAMPLES = 16
#: Request size (poses x samples) from which a pilot is worth running.
PILOT_FROM = 100 * PILOT_SAMPLES
#: Estimated seconds above which a run needs confirming (``yes``), and above which it is announced.
CONFIRM_SECONDS = 3600.0
ANNOUNCE_SECONDS = 60.0
#: A finished run this many times longer, or shorter, than its estimate is reported.
ESTIMATE_FACTOR = 3.0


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


def _timings(pilot, p: int, s: int, shape: tuple[int, int], repeat: int = 2) -> tuple[float, float, int]:
    """``(time, again, bytes)``: the fastest of ``repeat`` timings of ``pilot(p, s)`` drawing
    its samples (a machine shared with other jobs only ever adds time), one more reading
    back what the kernel kept, and the bytes it kept."""
    from ..reliability.batch import cached_feature_bytes, shaped_as

    times = []
    for i in range(repeat):
        with shaped_as(*shape):  # each timing from an empty cache
            times.append(time_pilot(pilot, p, s))
            kept = cached_feature_bytes()  # what this call left for the next
            again = time_pilot(pilot, p, s) if kept and i == repeat - 1 else None
    fresh = min(times)
    return fresh, fresh if again is None else again, kept


def _bilinear(t: dict, p1: int, p2: int, s1: int, s2: int) -> list[float]:
    """``[a, b, c, d]`` of ``t(p, s) = a + b p + c s + d p s`` through four timings
    (clipped at 0 against timing noise)."""
    dp, ds = p2 - p1, s2 - s1
    d = max(0.0, (t[p2, s2] - t[p2, s1] - t[p1, s2] + t[p1, s1]) / (dp * ds)) if dp and ds else 0.0
    c = max(0.0, (t[p1, s2] - t[p1, s1]) / ds - d * p1) if ds else 0.0
    b = max(0.0, (t[p2, s1] - t[p1, s1]) / dp - d * s1) if dp else 0.0
    a = max(0.0, t[p1, s1] - b * p1 - c * s1 - d * p1 * s1)
    return [a, b, c, d]


def _at(k: list[float], p: float, s: float) -> float:
    return k[0] + k[1] * p + k[2] * s + k[3] * p * s


def _larger(seconds: float, p: int, s: int, batch: int, samples: int) -> tuple[int, int]:
    """Poses and samples of the refining timing: ``p`` and ``s`` doubled in turn (each at
    most 8 times, within the real call) while the timing stays under :data:`REFINE_TIMING`."""
    top_p, top_s = min(8 * p, batch), min(8 * s, samples)
    for step in range(6):
        if 2 * seconds > REFINE_TIMING:
            break
        if p < top_p and (step % 2 == 0 or s >= top_s):
            p = min(2 * p, top_p)
        elif s < top_s:
            s = min(2 * s, top_s)
        else:
            break
        seconds *= 2
    return p, s


def _refined(k: list[float], pilot, shape, p1: int, p3: int, s3: int, got: dict) -> list[float]:
    """``[a, b, c, d]`` with ``c`` and ``d`` from timings at ``p1`` and ``p3`` poses, both at
    the larger ``s3`` samples (the fastest of 3; ``a``, ``b`` kept): the terms in ``s``
    then come from the timings they dominate."""
    a, b, c, d = k
    got[p3, s3] = _timings(pilot, p3, s3, shape, repeat=3)
    low = got[p3, s3][0] if p3 == p1 else _timings(pilot, p1, s3, shape, repeat=3)[0]
    if p3 > p1:
        d = max(0.0, ((got[p3, s3][0] - low) / (p3 - p1) - b) / s3)
    c = max(0.0, (low - a - b * p1) / s3 - d * p1)
    return [a, b, c, d]


def batched_estimate(
    pilot: Callable[[int, int], object],
    *,
    poses: int,
    samples: int,
    calls: int = 1,
    workers: int = 1,
    pilot_poses: tuple[int, int] = (PILOT_POSES, 4 * PILOT_POSES),
) -> tuple[float, int, int]:
    """``(seconds, p, s)`` of ``calls`` calls of a computation over ``poses / calls`` poses
    each (run by ``workers`` processes), from a pilot timed at two pose counts
    (``pilot_poses``) and two sample counts (the largest run: ``p`` poses, ``s`` samples).

    A batched computation shares work between the poses of one call (common random
    numbers: the samples are drawn once per call), so its cost is not proportional to the
    poses: the pilot fits ``t(p, s) = a + b p + c s + d p s`` through its four timings
    and evaluates it at the real call. Unless the proportional extrapolation of its largest
    timing (an upper bound) is under :data:`REFINE_SECONDS`, two more timings at up to 8
    times the samples, at the smaller and up to 8 times the larger pose count (the
    fastest of 3 each, about :data:`REFINE_TIMING` seconds), give the terms in samples
    (``c``, ``d``) again: those that extrapolate most, from the timings they dominate.
    The batched kernel is timed in the form and block size the real call takes
    (:func:`pinclear.reliability.batch.shaped_as`: it switches from linear to quadratic
    with the poses of a call), drawing its samples; when it keeps its drawn features for
    the next call with the same seed (designs of a sweep, chunks of a region in one
    process), the calls after each process's first are charged without the draws
    (measured: the pilot's largest call once more), if the real sample count fits its cache.

    Raises:
        PinclearError: whatever the pilot raised.
    """
    from ..reliability.batch import FEATURE_CACHE_BYTES

    batch = max(1, round(poses / max(1, calls)))
    calls = max(1, round(poses / batch))
    workers = max(1, min(workers, calls))
    p1, p2 = (min(n, batch) for n in pilot_poses)
    s1 = min(PILOT_SAMPLES, samples)
    s2 = min(4 * s1, samples)
    pilot(1, min(WARM_UP_SAMPLES, s1))
    shape = (batch, samples)
    got = {
        (p, s): _timings(pilot, p, s, shape) for p in dict.fromkeys((p1, p2)) for s in dict.fromkeys((s1, s2))
    }
    k = _bilinear({key: v[0] for key, v in got.items()}, p1, p2, s1, s2)
    # cost grows at most in proportion to poses x samples: below that bound, no refinement
    bound = got[p2, s2][0] * batch / p2 * samples / s2 * calls / workers
    p3, s3 = _larger(got[p2, s2][0], p2, s2, batch, samples)
    if bound > REFINE_SECONDS and (p3, s3) != (p2, s2):
        k = _refined(k, pilot, shape, p1, p3, s3, got)
        p2, s2 = p3, s3
    fresh, again, kept = got[p2, s2]
    saved = 0.0
    if kept and samples * kept / s2 <= FEATURE_CACHE_BYTES:
        saved = min(max(0.0, fresh - again) / s2, k[2]) * samples  # the draws a later call skips
    return (calls * _at(k, batch, samples) - (calls - workers) * saved) / workers, p2, s2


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
            f"pass yes=True to run it anyway, or {hint}"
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
    flag: str = "n_samples",
    hint: str = "ask for fewer samples",
    shared: bool = False,
    calls: int = 1,
    workers: int = 1,
    pilot_poses: tuple[int, int] = SHARED_PILOT_POSES,
) -> float | None:
    """Time ``pilot(p, s)`` (the real computation on ``p`` poses, ``s`` samples each) and
    extrapolate to ``poses`` x ``samples``.

    Args:
        pilot: Runs the computation on its first ``p`` poses with ``s`` samples per pose.
        poses: Poses of the whole request (designs x poses for a sweep).
        samples: Samples per pose of the request (None: the method takes none, no pilot).
        yes: The user's ``--yes``.
        command: The command's name, for messages.
        flag: The parameter that sets the sample count (``"n_samples"``; a command line
            passes its option, ``"--samples"``).
        hint: What to change besides ``--yes``.
        shared: The poses of a call share their samples (the batched Monte Carlo kernel):
            :func:`batched_estimate` over ``calls`` calls on ``workers`` processes, not a
            cost proportional to the poses (:func:`pilot_estimate`).
        calls: Calls the poses are split into (designs of a sweep, chunks of a region).
        workers: Processes running the calls at the same time.
        pilot_poses: The two pose counts of a ``shared`` pilot.

    Returns:
        The estimated seconds, or None when no pilot ran (a small request, or the pilot
        itself failed: the real run then reports the error).

    Raises:
        InvalidParameterError: estimated over :data:`CONFIRM_SECONDS` without ``yes``.
    """
    if not samples or poses < 1 or poses * samples < PILOT_FROM:
        return None
    try:
        if shared:
            seconds, p, s2 = batched_estimate(
                pilot,
                poses=poses,
                samples=samples,
                calls=calls,
                workers=workers,
                pilot_poses=pilot_poses,
            )
        else:
            seconds, p, s2 = pilot_estimate(pilot, poses=poses, samples=samples)
    except PinclearError:
        return None
    confirm_duration(
        seconds,
        yes=yes,
        command=command,
        request=f"with {flag}{' ' if flag.startswith('-') else '='}{samples} over {plural(poses, 'pose')}",
        pilot=f"{plural(p, 'pose')} x {s2} samples",
        hint=hint,
    )
    return seconds


def report_duration(estimate: float | None, seconds: float, command: str) -> str | None:
    """The line printed on stderr when a finished run took over :data:`ESTIMATE_FACTOR`
    times more or less than its estimate, else None (nothing printed).

    Compared whenever an estimate exists and the estimate or the run reaches
    :data:`ANNOUNCE_SECONDS`: below a minute both sides, the pilot's one-time costs and
    the machine's other jobs weigh more than the extrapolation, and nothing long was at
    stake; above it an estimate far off in either direction (a run announced at an hour
    that takes a minute, or one unannounced that takes ten) is a model that does not fit.

    Args:
        estimate: The seconds :func:`check_duration` returned (None: no pilot ran).
        seconds: The run's wall time, timed by the command from after the pilot.
        command: The command's name, for the message.
    """
    if estimate is None or not (estimate > 0 and math.isfinite(seconds)):
        return None
    ratio = seconds / estimate
    if max(estimate, seconds) < ANNOUNCE_SECONDS or 1 / ESTIMATE_FACTOR <= ratio <= ESTIMATE_FACTOR:
        return None
    line = (
        f"pinclear {command}: the run took {format_duration(seconds)}, {ratio:.2g}x the estimated "
        f"{format_duration(estimate)}: the timed pilot's extrapolation in poses x samples "
        "does not fit this request"
    )
    print(line, file=sys.stderr)
    return line
