"""The nonlinear ``p_f`` with the linear model as a control variate (method ``mc-cv``).

On common samples the exact and the control's failure indicators rarely differ, so
``p_nl = p_ctrl + E[1_nl - 1_ctrl]``: ``p_ctrl`` by the exact method on the control's
limit state (the first-order model, or the conditional second-order one where that is
visibly off), the difference from paired samples evaluated exactly only near the
failure surface (Horvitz-Thompson weights elsewhere, so unbiased for any band).
docs/methods.md ("The nonlinear model") holds the derivation, the bands and the
measurements. The linearisation check of a linear result is in
:mod:`pinclear.reliability.linearisation`. No Pinocchio here.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from .._validate import choice, fraction, integer, resolve_seed
from ..errors import InvalidParameterError
from .linearisation import LinearisationCheck, linearisation_check, with_linearisation_check
from .paired_sampling import (
    CONTROLS,
    QUADRATIC_SHARE,
    SETTLE_ROWS,
    _Bands,
    _chunk,
    _linear_of,
    _linear_pf,
    _Part,
    _pick_control,
    _settle,
    _Tally,
)
from .result import Diagnostics, ReliabilityResult

__all__ = [
    "CONTROLS",
    "LinearisationCheck",
    "control_variate_pf",
    "linearisation_check",
    "with_linearisation_check",
]


def control_variate_pf(
    limit_state,
    *,
    n_samples: int | None = None,
    target_cov: float | None = 0.01,
    max_samples: int = 4_000_000,
    seed: int | None = 0,
    rng: np.random.Generator | None = None,
    chunk_size: int = 1 << 14,
    pilot: int = 256,
    out_fraction: float | None = None,
    control: str = "auto",
) -> ReliabilityResult:
    """Nonlinear ``p_f`` as ``p_ctrl + E[1_nl - 1_ctrl]`` (see the module docstring).

    Args:
        limit_state: A paired limit state (``errors`` exact, ``.linear`` first order).
        n_samples: A fixed budget of samples, all counted: the pilot, the pairs and
            ``p_ctrl``'s (up to half of what the pilot leaves; the pairs take the
            rest). Refused below ``pilot + 2 * MIN_PART``.
        target_cov: Target coefficient of variation of ``p_nl`` (default 1%), split in
            variance between ``p_ctrl`` (half; 30% with the quadratic control) and the
            difference.
        max_samples: Cap on all the samples of a ``target_cov`` run (pilot, pairs and
            ``p_ctrl``'s, shared as for ``n_samples``).
        seed: Seed of the randomness when ``rng`` is not given.
        rng: Generator of the randomness (wins over ``seed``; ``p_ctrl`` and the pairs use
            independent streams).
        chunk_size: Paired samples per chunk at most (the first chunks are smaller).
        pilot: Paired samples of the pilot that sets the band (256: at the 5R point
            (0.03, 0.12) m 512 cost 20% more time and gave no narrower bands).
        out_fraction: Probability ``pi`` of evaluating a sample outside the band
            (default 2%; 0.5% with the quadratic control).
        control: ``"linear"`` (the first-order model), ``"quadratic"`` (the conditional
            second-order model, screened by the full one) or ``"auto"`` (quadratic
            where the linear pilot band exceeds ``AUTO_BAND`` and the model applies: a
            screw backend and ``xi="independent"``).
    """
    linear = _linear_of(limit_state)
    target = fraction("target_cov", target_cov if target_cov is not None else 0.01)
    max_samples = integer("max_samples", max_samples)
    gen, seed_used = resolve_seed(seed, rng)
    lin_seed, pair_gen = int(gen.integers(2**31)), np.random.default_rng(gen.integers(2**63))
    start = time.perf_counter()
    pilot = integer("pilot", pilot)
    total = max_samples if n_samples is None else integer("n_samples", n_samples)
    budget = _budget(total, pilot, "max_samples" if n_samples is None else "n_samples")
    picked, unclosed = _pick_control(
        limit_state, linear, choice("control", control, CONTROLS), pair_gen, pilot
    )
    if picked is None:
        plain = None if n_samples is None else n_samples - pilot
        res = _plain(limit_state, unclosed, plain, target, max_samples - pilot, lin_seed, seed_used, start)
        extras = {**res.extras, "pilot_samples": pilot}  # the pilot's exact evaluations
        return replace(res, n_evaluations=res.n_evaluations + pilot, extras=extras)
    ctrl, (h, pilot_flips, pilot_widest, inner) = picked
    quadratic = ctrl.name == "quadratic"
    out = fraction(
        "out_fraction", out_fraction if out_fraction is not None else (0.005 if quadratic else 0.02)
    )
    share = QUADRATIC_SHARE if quadratic else 0.5  # of the variance, left to p_ctrl at least
    tally = _Tally(evaluated=ctrl.setup_evaluations + pilot, exact_flips=pilot_flips, widest=pilot_widest)
    bands = _Bands(h, inner, min(1.0, 10.0 * out), out)
    # the linear p_ctrl is cheap and overshoots its target: first, the pairs fill the rest;
    # the quadratic one is dearer and the pairs overshoot (their minimum): it goes last.
    # The budget (n_samples, else max_samples) = pilot + pairs + p_ctrl's samples: p_ctrl gets up to half
    # of what the pilot leaves (the quadratic one up to QUADRATIC_RESERVE; both stop at
    # their target within it), the pairs the rest.
    lin_target = target * math.sqrt(share)
    lin = None if quadratic else _linear_pf(ctrl.state, lin_target, lin_seed, max_samples, budget)
    reserve = min(budget, QUADRATIC_RESERVE) if lin is None else lin.n_samples
    limit = total - pilot - reserve
    first = min(chunk_size, 2048)
    parts: list[_Part] = []
    done = tally  # the tally with the pending chunks as if their exact evaluations changed nothing
    while tally.n < limit:
        if tally.exact_flips >= 10:  # the flips seen so far (earlier chunks only: unbiased)
            bands = bands._replace(inner=min(h, max(ctrl.floor, 2.0 * tally.widest)))
        k = min(chunk_size, max(first, done.n), limit - done.n)
        parts.append(_chunk(limit_state, ctrl, pair_gen, k, bands))
        done = done.add(parts[-1].z, k, 0, 0, hits=parts[-1].hits, group=parts[-1].group)
        enough = done.n >= 8192 and (done.flips >= 30 or done.n >= 2 * chunk_size)
        stop = n_samples is None and enough and _reached(done, lin, target, share)
        pending = sum(p.idx.size for p in parts)
        if stop or done.n >= limit or pending >= SETTLE_ROWS or tally.exact_flips < 10:
            tally, parts = _settle(limit_state, tally, parts), []
            done = tally
            enough = tally.n >= 8192 and (tally.flips >= 30 or tally.n >= 2 * chunk_size)
            if n_samples is None and enough and _reached(tally, lin, target, share):
                break
    if lin is None:
        rest = total - pilot - tally.n
        lin_target = _control_target(tally, target, share, n_samples)
        lin = _linear_pf(ctrl.state, lin_target, lin_seed, max_samples, rest)
    seconds = time.perf_counter() - start
    return _cv_result(limit_state, lin, tally, bands, seconds, seed_used, target, n_samples, ctrl, pilot)


#: Samples a fixed budget keeps for the quadratic ``p_ctrl`` (computed after the pairs)
#: at most; the pairs take the rest.
QUADRATIC_RESERVE = 8192

#: Fewest samples a fixed mc-cv budget leaves to the pairs and to ``p_ctrl`` each.
MIN_PART = 256


def _budget(n_samples: int, pilot: int, name: str = "n_samples") -> int:
    """``p_ctrl``'s share of a budget ``n_samples`` (the pilot counts toward it).

    Raises:
        InvalidParameterError: a budget too small for the pilot and both parts.
    """
    minimum = pilot + 2 * MIN_PART
    if n_samples < minimum:
        raise InvalidParameterError(
            f"{name}={n_samples} is below mc-cv's minimum {minimum} (a pilot of {pilot} paired "
            f"samples, then at least {MIN_PART} each for the pairs and for the control); give "
            f"{name} >= {minimum}, or use method 'mc'"
        )
    return (n_samples - pilot) // 2


def _plain(ls, unclosed: float, n_samples, target: float, max_samples: int, seed: int, seed_used, start):
    """Plain Monte Carlo on the exact kinematics, where the pilot's loops often did not
    close: those failures are invisible to any control (it would flip on each of them)."""
    from . import estimate

    size = {"n_samples": n_samples} if n_samples is not None else {"target_cov": target}
    res = estimate(ls, "mc", max_samples=max_samples, seed=seed, **size)
    note = (
        f"{unclosed:.0%} of the pilot's samples could not re-close the loop (counted as failures, which "
        "no control variate sees): every sample was evaluated exactly (plain Monte Carlo)"
    )
    diag = replace(res.diagnostics, trusted=False, warnings=(*res.diagnostics.warnings, note))
    details = {"control": "none", "pilot_unclosed": unclosed}
    return replace(
        res,
        method="mc-cv",
        seed=seed_used,
        seconds=time.perf_counter() - start,
        diagnostics=replace(diag, details={**diag.details, **details}),
        extras={**res.extras, "model": "nonlinear", "note": ls.note, **details},
    )


def _reached(tally: _Tally, lin, target: float, share: float) -> bool:
    """The pairs are enough: the total error bar within the target (``p_ctrl`` known),
    or the difference's within its part of it (``p_ctrl`` still to come)."""
    if lin is not None:
        p = lin.p_f + tally.mean
        return p > 0.0 and math.hypot(lin.std_error or 0.0, tally.std_error) <= target * p
    p = tally.p_control + tally.mean
    return p > 0.0 and tally.std_error <= target * p * math.sqrt(1.0 - share)


def _control_target(tally: _Tally, target: float, share: float, fixed) -> float:
    """Coefficient of variation asked of ``p_ctrl``: what the difference left of the
    target variance (at least the ``share`` of it), less 5% (``p_ctrl`` is only known
    roughly from the pairs: without it the total came out up to 2% above the target)."""
    p = tally.p_control + tally.mean
    if fixed is not None or p <= 0.0 or tally.p_control <= 0.0:
        return target * math.sqrt(share)
    room = max((target * p) ** 2 - tally.std_error**2, share * (target * p) ** 2)
    return min(0.5, 0.95 * math.sqrt(room) / tally.p_control)


def _cv_result(
    ls, lin, tally: _Tally, bands, seconds, seed, target, fixed, ctrl, pilot: int = 0
) -> ReliabilityResult:
    p = min(1.0, max(0.0, lin.p_f + tally.mean))
    se = math.sqrt((lin.std_error or 0.0) ** 2 + tally.std_error**2)
    warnings = []
    if fixed is None and (p <= 0.0 or se / p > target):
        warnings.append(
            f"target coefficient of variation {target} not reached within {tally.n} paired samples"
        )
    if tally.unclosed:
        warnings.append(
            f"{tally.unclosed} exactly evaluated samples could not re-close the loop (counted as failures)"
        )
    if ls.near_singular:
        warnings.append("the pose is near a type II singularity: errors grow without bound there")
    details = {
        "p_control": lin.p_f,
        "p_control_std_error": lin.std_error,
        "control_method": lin.method,
        "control": ctrl.name,
        "nested_screen": ctrl.nested,
        "difference": tally.mean,
        "difference_std_error": tally.std_error,
        "paired_samples": tally.n,
        "exact_evaluations": tally.evaluated,
        "flips": tally.flips,
        "band": bands.h,
        "inner_band": bands.inner,
        "unclosed": tally.unclosed,
    }
    return ReliabilityResult(
        method="mc-cv",
        p_f=p,
        std_error=se,
        ci95=(max(0.0, p - 1.96 * se), min(1.0, p + 1.96 * se)),
        n_samples=pilot + tally.n + lin.n_samples,
        n_evaluations=tally.evaluated + lin.n_evaluations,
        seconds=seconds,
        seed=seed,
        e_max=ls.e_max,
        component=ls.component,
        diagnostics=Diagnostics(
            near_singular=bool(ls.near_singular),
            trusted=not warnings or (len(warnings) == 1 and "singularity" in warnings[0]),
            warnings=tuple(warnings),
            details=details,
        ),
        clearance=ls.clearance,
        extras={"model": "nonlinear", "note": ls.note, **details},
    )
