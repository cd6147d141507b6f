"""The linearisation check: is a linear result's bias against the exact kinematics small?

After a *linear* result the check estimates ``D = p_nl - p_lin`` on paired samples (the
control-variate machinery of ``mc-cv`` with the first-order control: the exact error
only near the failure surface, Horvitz-Thompson weights elsewhere, so unbiased) until
its standard error is below ``threshold / POWER_FACTOR`` or the budget is spent. The
threshold is the bias that matters: ``max(3 x the result's standard error, 5% of p_f)``.
At that standard error a bias of the threshold is seen with ~90% probability by the
5% two-sided rule the verdict uses (docs/verdicts.md, docs/methods.md).

Verdicts: ``"passed"`` (a bias of the threshold would have been seen), ``"failed"``
(the result is not trusted; the nonlinear estimate ``p_lin + D`` and its error bar are
given, with what to run instead) or ``"inconclusive"`` (the budget was spent first: the
result is not reported as checked, its ``trusted`` stays as its method says).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np

from .._serialize import to_jsonable
from .._validate import integer
from .paired_sampling import _band, _Bands, _chunk, _control, _e_t, _linear_of, _settle, _Tally
from .result import ReliabilityResult, std_normal_cdf

__all__ = [
    "POWER_FACTOR",
    "RELATIVE_BIAS",
    "LinearisationCheck",
    "linearisation_check",
    "with_linearisation_check",
]

#: The bias that matters, relative to ``p_f`` (or 3 standard errors where larger).
RELATIVE_BIAS = 0.05
#: The difference is estimated until its standard error is ``threshold / POWER_FACTOR``:
#: a bias of ``threshold`` is then seen with probability ``Phi(3.3 - 1.96)`` ~ 91%.
POWER_FACTOR = 3.3
#: Two-sided 5% quantile of the verdict.
Z_TEST = 1.959964
#: Paired samples before any stop (a run of zero flips says little before).
MIN_PAIRS = 4096
#: Flips seen before a plain bias stops the estimate early (its error bar is then credible).
EARLY_FLIPS = 30
#: What a library user runs instead of a linear result the check fails.
LIBRARY_REMEDY = 'estimate(<the nonlinear limit state>, "mc-cv") gives the nonlinear p_f'

Verdict = Literal["passed", "failed", "inconclusive"]


@dataclass(frozen=True)
class LinearisationCheck:
    """What the paired exact samples say about a linear result.

    Attributes:
        verdict: ``"passed"``, ``"failed"`` or ``"inconclusive"`` (budget spent).
        difference: Estimated ``p_nl - p_lin``.
        std_error: Its standard error.
        threshold: The bias that matters: ``max(3 std_error of the result, 5% p_f)``.
        target_std_error: ``threshold / POWER_FACTOR``, where the estimate stops.
        power: Probability that a bias of ``threshold`` fails the check at the final
            ``std_error``.
        n_pairs: Paired samples drawn.
        n_evaluated: Exact evaluations spent (pilot included).
        flips: Paired samples whose failure indicators differ.
        band: Half-width of the pilot's band, relative to ``e_max``.
        max_relative_difference: Largest ``|e_nl - e_lin| / e_lin`` in the pilot.
        nonlinear_p_f: ``p_lin + difference`` (the ``mc-cv`` estimate with the linear
            control); None when the result has no error bar.
        nonlinear_std_error: Its standard error.
        budget: The limits the check ran under.
        seconds: Wall time of the check.
        trusted: False when the check failed.
        message: Plain-language verdict.
    """

    verdict: Verdict
    difference: float
    std_error: float
    threshold: float
    target_std_error: float
    power: float
    n_pairs: int
    n_evaluated: int
    flips: int
    band: float
    max_relative_difference: float
    nonlinear_p_f: float | None
    nonlinear_std_error: float | None
    budget: dict = field(default_factory=dict)
    seconds: float = 0.0
    trusted: bool = True
    message: str = ""

    @property
    def checked(self) -> bool:
        """True when the check reached its power (passed or failed)."""
        return self.verdict != "inconclusive"

    def to_dict(self) -> dict:
        """JSON-friendly dictionary."""
        return {**to_jsonable(self), "checked": self.checked}


def _power(threshold: float, se: float) -> float:
    """Probability that ``N(threshold, se)`` exceeds the failing bound."""
    if not math.isfinite(se) or se <= 0.0 or threshold <= 0.0:
        return 0.0 if not math.isfinite(se) or threshold <= 0.0 else 1.0
    return 1.0 - std_normal_cdf((max(Z_TEST * se, threshold / 2.0) - threshold) / se)


def _fails(d: float, se: float, threshold: float) -> bool:
    """Significant at 5% two-sided and at least half the threshold."""
    return abs(d) > max(Z_TEST * se, threshold / 2.0)


def _pairs(paired, ctrl, gen, bands: _Bands, tally: _Tally, pilot_rate, threshold, limits, start) -> _Tally:
    """Paired chunks until the error bar reaches ``threshold / POWER_FACTOR``, a bias is
    plain, or the budget ``(max_evaluations, max_pairs, max_seconds, chunk_size)`` is
    spent or would be by the pairs the error bar still asks for."""
    max_evaluations, max_pairs, max_seconds, chunk_size = limits
    target = threshold / POWER_FACTOR
    first_room = int(max(max_evaluations - tally.evaluated, 0) / max(pilot_rate, 1e-9))
    k = max(1, min(chunk_size, MIN_PAIRS, max_pairs, first_room))
    while True:
        if tally.exact_flips >= 10:
            bands = bands._replace(inner=min(bands.h, max(ctrl.floor, 2.0 * tally.widest)))
        tally = _settle(paired, tally, [_chunk(paired, ctrl, gen, k, bands)])
        d, se = tally.mean, tally.std_error
        plain = tally.flips >= EARLY_FLIPS and abs(d) - 3.0 * se > threshold / 2.0
        if tally.n >= MIN_PAIRS and (se <= target or plain):
            break
        spent = time.perf_counter() - start
        rate = tally.evaluated / tally.n
        room = min(max_pairs - tally.n, int((max_evaluations - tally.evaluated) / max(rate, 1e-9)))
        if room <= 0 or (max_seconds is not None and spent >= max_seconds):
            break
        # pairs still needed: from the error bar so far, and at least what the floor
        # sqrt(3) / n of the standard error asks; beyond the budget it is inconclusive now
        floor = math.sqrt(3.0) / target if target > 0.0 else math.inf
        spread = tally.n * (se / target) ** 2 if se > 1.0001 * math.sqrt(3.0) / tally.n else 0.0
        need = max(floor, spread) - tally.n
        if floor - tally.n > room or (tally.flips >= 10 and need > room):
            break
        k = int(min(chunk_size, room, max(2048, 1.1 * need)))
    return tally


def _message(verdict: Verdict, d, se, threshold, target, tally: _Tally, p_nl, se_nl, remedy: str) -> str:
    """The plain-language verdict."""
    if verdict == "failed":
        nl = f": the nonlinear p_f is {p_nl:.4g} +/- {se_nl:.2g}" if p_nl is not None else ""
        return (
            f"linearisation check failed: the exact kinematics give p_f {d:+.3g} (+/- {se:.2g}) away "
            f"from the first-order result, more than the bias that matters ({threshold:.2g}){nl}; "
            f"the first-order model is not trusted here: {remedy}"
        )
    if verdict == "passed":
        return (
            f"linearisation check passed: p_nl - p_lin = {d:+.2g} +/- {se:.2g} on {tally.n} pairs "
            f"({tally.evaluated} exact evaluations); a bias of {threshold:.2g} would have been seen "
            f"with probability {_power(threshold, se):.0%}"
        )
    return (
        f"linearisation unchecked (inconclusive within budget): p_nl - p_lin = {d:+.2g} +/- {se:.2g} "
        f"after {tally.evaluated} exact evaluations, short of the {target:.2g} needed to see a bias "
        f"of {threshold:.2g}"
    )


def linearisation_check(
    result: ReliabilityResult,
    paired,
    *,
    relative: float = RELATIVE_BIAS,
    max_evaluations: int = 50_000,
    max_pairs: int = 4_000_000,
    max_seconds: float | None = None,
    pilot: int = 256,
    chunk_size: int = 1 << 15,
    seed: int | None = 12345,
    remedy: str = LIBRARY_REMEDY,
) -> LinearisationCheck:
    """Estimate the bias ``p_nl - p_lin`` of a linear ``result`` with the power to see it.

    The paired difference runs until its standard error is at most
    ``threshold / POWER_FACTOR`` (``threshold = max(3 result.std_error, relative p_f)``),
    stops early once a bias is plain (``|D| - 3 se > threshold / 2`` after
    ``EARLY_FLIPS`` flips), or when ``max_evaluations`` exact evaluations, ``max_pairs``
    pairs or ``max_seconds`` are spent, or would be by the pairs the error bar so far
    still asks for (so a check that cannot reach its power stops after one chunk: below
    ``p_f ~ 114 / max_pairs``, 3e-5 by default, it is inconclusive). Failed when
    ``|D| > max(1.96 se, threshold / 2)``; passed when not and the target standard error
    was reached; inconclusive otherwise.

    Args:
        result: The linear result (its ``std_error`` sets the threshold; 0 if None).
        paired: A paired limit state (e.g. :class:`~pinclear.limit_state.NonlinearLimitState`).
        relative: The relative bias that matters (default 5%).
        max_evaluations: Budget of exact evaluations.
        max_pairs: Budget of paired samples.
        max_seconds: Budget of wall time (None: none; the verdict then depends only on
            the seed).
        pilot: Exact evaluations of the pilot that sets the band.
        chunk_size: Paired samples per chunk at most.
        seed: Seed of the check's own samples.
        remedy: What to run instead, said when the check fails.
    """
    start = time.perf_counter()
    linear = _linear_of(paired)
    max_evaluations = integer("max_evaluations", max_evaluations)
    max_pairs = integer("max_pairs", max_pairs)
    bar = result.std_error or 0.0
    threshold = max(3.0 * bar, relative * result.p_f)
    target = threshold / POWER_FACTOR
    gen = np.random.default_rng(seed)
    ctrl = _control(paired, linear, "linear")
    u = gen.standard_normal((integer("pilot", pilot), paired.dim))
    e_nl = _e_t(paired, u)
    h, _, _, inner = _band(ctrl, u, e_nl, paired.e_max)
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = np.abs(e_nl - ctrl.cheap(u)[1]) / ctrl.cheap(u)[1]
    max_rel = float(np.max(np.where(np.isfinite(rel), rel, np.inf))) if rel.size else 0.0
    bands = _Bands(h, inner, 0.2, 0.02)
    pilot_rate = float(np.mean(bands.inclusion(np.abs(ctrl.cheap(u)[1] / paired.e_max - 1.0))))
    limits = (max_evaluations, max_pairs, max_seconds, chunk_size)
    tally = _pairs(paired, ctrl, gen, bands, _Tally(evaluated=pilot), pilot_rate, threshold, limits, start)
    d, se = tally.mean, tally.std_error
    failed = _fails(d, se, threshold)
    verdict: Verdict = "failed" if failed else ("passed" if se <= target else "inconclusive")
    p_nl = result.p_f + d if result.std_error is not None else None
    se_nl = math.hypot(bar, se) if p_nl is not None else None
    budget = {"max_evaluations": max_evaluations, "max_pairs": max_pairs, "max_seconds": max_seconds}
    msg = _message(verdict, d, se, threshold, target, tally, p_nl, se_nl, remedy)
    return LinearisationCheck(
        verdict=verdict,
        difference=d,
        std_error=se,
        threshold=threshold,
        target_std_error=target,
        power=_power(threshold, se),
        n_pairs=tally.n,
        n_evaluated=tally.evaluated,
        flips=tally.flips,
        band=h,
        max_relative_difference=max_rel,
        nonlinear_p_f=p_nl,
        nonlinear_std_error=se_nl,
        budget=budget,
        seconds=time.perf_counter() - start,
        trusted=not failed,
        message=msg,
    )


def with_linearisation_check(result: ReliabilityResult, paired, **options) -> ReliabilityResult:
    """``result`` with the check in ``diagnostics.details["linearisation"]``: not
    trusted, with the message as a warning, when it failed; the message as a warning
    (``trusted`` unchanged) when it was inconclusive."""
    check = linearisation_check(result, paired, **options)
    diag = result.diagnostics
    details = {**diag.details, "linearisation": check.to_dict()}
    warnings = diag.warnings if check.verdict == "passed" else (*diag.warnings, check.message)
    new = replace(diag, trusted=diag.trusted and check.trusted, warnings=warnings, details=details)
    return replace(result, diagnostics=new)
