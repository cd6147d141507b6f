"""Which clearance matters: derivatives of ``p_f`` (or a GRI) with respect to the clearance model.

:func:`sensitivity` takes one pose: a limit state (a
:class:`~pinclear.limit_state.ClearanceLimitState`, ``q`` not needed), or a
:class:`~pinclear.mechanisms.protocol.Mechanism` and ``q``, or anything
:func:`~pinclear.mechanisms.load_mechanism` accepts (a robot name, a URDF path, a
``pin.Model`` / ``RobotWrapper``) with ``q`` and ``frame``. :func:`region_sensitivity`
does the same for the GRI over a region. Both estimate the derivatives on the samples of
``p_f`` itself (:mod:`pinclear.reliability.sensitivity`): one call costs about one
``p_f`` estimate (Monte Carlo) whatever the number of parameters.

Reported per joint and parameter: ``dp_f/dmean`` at fixed cov (the spread scales with
the mean) in [1/rad] or [1/m], its standard error, and the elasticity
``mean / p_f * dp_f/dmean`` (the relative change of ``p_f`` per relative change of the
mean: unit-free, so the parameters compare). Per joint: the elasticity of scaling its
four magnitudes together (the ranking), and its exact share of ``E[e_T^2]``.
"""

from __future__ import annotations

import concurrent.futures
import math
import time
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from .._validate import choice
from ..errors import InvalidParameterError
from ..execution.execution import Execution
from ..reliability.degenerate import refuse_exact
from ..reliability.sensitivity import (
    DEFAULT_MC_SAMPLES,
    PARAMETERS,
    exact_sensitivities,
    mc_sensitivities,
    mean_square_shares,
)
from .sensitivity_result import JointSensitivity, ParameterSensitivity, SensitivityResult

__all__ = [
    "JointSensitivity",
    "ParameterSensitivity",
    "SensitivityResult",
    "form_importance",
    "region_sensitivity",
    "sensitivity",
]

METHODS = ("mc", "exact")
#: A name of :data:`METHODS`.
SensitivityMethod = Literal["mc", "exact"]


def _limit_state(target, q, frame, clearance, e_max, component, allow_outside_limits=False):
    """``(limit state, robot name, frame name)`` from what :func:`sensitivity` accepts."""
    if hasattr(target, "conditional_gaussian") and hasattr(target, "rows"):
        return target, "", ""
    mech = _mechanism(target, frame, clearance, e_max, component)
    if q is None:
        raise InvalidParameterError("q is required when a mechanism or a robot is given (one pose)")
    pose = mech.pose(q, allow_outside_limits=allow_outside_limits)
    return mech.limit_state_at(pose.q), mech.name, mech.frame


def _mechanism(target, frame, clearance, e_max, component):
    from ..mechanisms import Mechanism, load_mechanism

    if isinstance(target, Mechanism):
        return target
    kw = {k: v for k, v in (("e_max", e_max), ("component", component)) if v is not None}
    return load_mechanism(target, frame=frame, clearance=clearance, **kw)


def _assemble(est, ls, shares, *, robot="", frame="", where="", importance=()) -> SensitivityResult:
    """The result from a :class:`~pinclear.reliability.sensitivity.SensitivityEstimate`."""
    res = ls.clearances
    p = est.p_f
    inv = 1.0 / p if p > 0.0 else math.nan
    params = tuple(
        ParameterSensitivity(
            joint=name,
            parameter=PARAMETERS[k],
            mean=float(res.means[j, k]),
            dpf_dmean=float(est.dmean[j, k]),
            std_error=float(est.dmean_se[j, k]),
            elasticity=float(res.means[j, k] * est.dmean[j, k] * inv),
        )
        for j, name in enumerate(res.joint_names)
        for k in range(5)
    )
    elast = est.dscale * inv
    order = np.argsort(-np.nan_to_num(elast, nan=-np.inf), kind="stable")
    rank = np.empty(res.n_joints, dtype=int)
    rank[order] = np.arange(1, res.n_joints + 1)
    joints = tuple(
        JointSensitivity(
            name=name,
            variance_share=float(shares["shares"][j]),
            covariance_share=float(shares["covariance_shares"][j]),
            elasticity=float(elast[j]),
            elasticity_std_error=float(est.dscale_se[j] * abs(inv)),
            rank=int(rank[j]),
        )
        for j, name in enumerate(res.joint_names)
    )
    return SensitivityResult(
        p_f=p,
        std_error=est.std_error,
        parameters=params,
        joints=joints,
        dpf_dcov=est.dcov,
        dpf_dcov_std_error=est.dcov_se,
        dpf_demax=est.demax,
        dpf_demax_std_error=est.demax_se,
        method=est.method,
        n_samples=est.n_samples,
        seed=est.seed,
        e_max=float(ls.e_max),
        cov=tuple(float(c) for c in res.cov),
        robot=robot,
        frame=frame,
        where=where,
        form_importance=tuple(importance),
        seconds=est.seconds,
        details=dict(est.details),
    )


def form_importance(limit_state, *, top: int = 5) -> tuple[dict, ...]:
    """FORM importance factors ``alpha_i^2`` at each design point found (CONVENTIONS 8:
    several), the ``top`` largest per point, named by joint and parameter."""
    from ..reliability import estimate

    res = limit_state.clearances
    names = [(j, p) for j in res.joint_names for p in PARAMETERS] + [
        (a, "actuator") for a in res.actuated_names
    ]
    out = []
    for dp in estimate(limit_state, "form").design_points:
        if dp.importance is None:
            continue
        imp = np.asarray(dp.importance, dtype=float)
        best = np.argsort(-imp)[:top]
        factors = [
            {"joint": names[i][0], "parameter": names[i][1], "importance": float(imp[i])} for i in best
        ]
        out.append({"beta": float(dp.beta), "factors": factors})
    return tuple(out)


def sensitivity(
    target,
    q=None,
    *,
    frame: str | None = None,
    clearance=None,
    e_max: float | None = None,
    component: str | None = None,
    method: SensitivityMethod = "mc",
    n_samples: int | None = None,
    seed: int | None = 0,
    with_form: bool = False,
    allow_outside_limits: bool = False,
) -> SensitivityResult:
    """Sensitivities of ``p_f`` at one pose to every clearance parameter.

    Args:
        target: A limit state (``q``, ``frame``, ``clearance``, ``e_max`` and
            ``component`` then ignored: the limit state has them), a Mechanism, or what
            :func:`~pinclear.mechanisms.load_mechanism` accepts (name, URDF, ``pin.Model``,
            ``RobotWrapper``).
        q: Configuration [rad, m] (closed chains: the active joint values).
        frame: As for :func:`~pinclear.mechanisms.load_mechanism`.
        clearance: As for :func:`~pinclear.mechanisms.load_mechanism`.
        e_max: As for :func:`~pinclear.mechanisms.load_mechanism`.
        component: As for :func:`~pinclear.mechanisms.load_mechanism`.
        method: ``"mc"`` (score-function weights; default 100 000 samples) or
            ``"exact"`` (differentiated conditional tails; default 4096 angle samples).
        n_samples: Samples (MC) or angle samples (exact).
        seed: Seed.
        with_form: Also run FORM and report its importance factors per design point.
        allow_outside_limits: Accept a ``q`` outside the joint limits.

    Example:
        >>> import pinclear.decisions as d
        >>> r = d.sensitivity("paper_3r", [0.3, -1.0, -1.2], n_samples=20_000, seed=1)
        >>> r.ranking()[0]
        'joint1'
    """
    choice("method", method, METHODS)
    ls, robot, frame_name = _limit_state(target, q, frame, clearance, e_max, component, allow_outside_limits)
    refuse_exact([ls], "sensitivity")
    options: dict[str, Any] = {"seed": seed} if n_samples is None else {"seed": seed, "n_samples": n_samples}
    est = mc_sensitivities(ls, **options) if method == "mc" else exact_sensitivities(ls, **options)
    importance = form_importance(ls) if with_form else ()
    where = "" if q is None else "q = [" + ", ".join(f"{v:.4g}" for v in np.ravel(q)) + "]"
    return _assemble(
        est, ls, mean_square_shares(ls), robot=robot, frame=frame_name, where=where, importance=importance
    )


def region_sensitivity(
    mechanism,
    region,
    *,
    method: SensitivityMethod = "mc",
    n_samples: int | None = None,
    seed: int | None = 0,
    on_unreachable: str = "error",
    q_seed=None,
    execution: Execution | None = None,
) -> SensitivityResult:
    """Sensitivities of the GRI (the weighted average of ``p_f`` over a region).

    ``"mc"``: every pose on common random numbers, the derivatives of the weighted
    average from the same samples (one pass, the cost of one GRI). ``"exact"``: pose by
    pose, the weighted sum of the per-pose estimates (independent seeds per pose, so
    the standard errors add in quadrature). The variance shares are the weighted mean of
    the per-pose shares of ``E[e_T^2]``.

    Args:
        mechanism: A Mechanism (serial or closed).
        region: A region of :mod:`pinclear.workspace.regions` or a Quadrature.
        method: As for :func:`sensitivity`.
        n_samples: As for :func:`sensitivity`.
        seed: As for :func:`sensitivity`.
        on_unreachable: As for :func:`~pinclear.workspace.indices.workspace_gri`.
        q_seed: As for :func:`~pinclear.workspace.indices.workspace_gri`.
        execution: Where the chunks run (:class:`~pinclear.execution.Execution`; its
            ``executor`` or ``client``, and ``chunk_size``). None: one piece, in-process.
            Its ``chunk_size`` splits the work (default with an executor or client:
            ``DEFAULT_CHUNK_SAMPLES`` / ``DEFAULT_CHUNK_POSES``). ``"mc"``: samples per
            chunk, chunk ``i`` seeded with :func:`pinclear.execution.chunk_seed`
            ``(seed, i)`` and the chunks' moments pooled (the estimate over all their
            samples: a different stream from the unchunked run, the same for the same
            ``chunk_size`` wherever it runs). ``"exact"``: poses per chunk (pose ``i``
            keeps its seed ``seed + i``, so the result equals the unchunked one bit for
            bit). An ``execution`` with a store or a progress callback is refused (none is
            kept or called here).
    """
    from ..workspace.indices import _solved_quadrature

    choice("method", method, METHODS)
    start = time.perf_counter()
    quad, _ = _solved_quadrature(mechanism, region, on_unreachable, q_seed)
    states = [mechanism.limit_state_at(q) for q in quad.configurations]
    refuse_exact(states, "region_sensitivity")
    w = np.asarray(quad.weights, dtype=float)
    w = w / w.sum()
    options: dict[str, Any] = {"seed": seed} if n_samples is None else {"seed": seed, "n_samples": n_samples}
    run = _Chunks.of(method, execution)
    if method == "mc":
        est = mc_sensitivities(states, weights=w, **options) if run is None else run.mc(states, w, options)
    else:
        est = _weighted_exact(states, w, options, run)
    shares = [mean_square_shares(ls) for ls in states]
    mean_shares = {
        key: np.tensordot(w, np.array([s[key] for s in shares]), axes=1)
        for key in ("shares", "covariance_shares")
    }
    out = _assemble(
        est, states[0], mean_shares, robot=mechanism.name, frame=mechanism.frame, where=quad.label
    )
    from dataclasses import replace

    return replace(out, seconds=time.perf_counter() - start, details={**out.details, "n_points": len(states)})


def _weighted_exact(states, w, options, run=None):
    """The weighted sum of per-pose exact estimates (seeds ``seed + i``; ``run``: in chunks of poses)."""
    from dataclasses import replace

    seed = options.get("seed") or 0
    if run is None:
        ests = [exact_sensitivities(ls, **{**options, "seed": seed + i}) for i, ls in enumerate(states)]
    else:
        ests = run.exact(states, options, seed)

    def wsum(attr):
        return sum(wi * np.asarray(getattr(e, attr), dtype=float) for wi, e in zip(w, ests, strict=True))

    def wse(attr):
        return np.sqrt(
            sum((wi * np.asarray(getattr(e, attr), dtype=float)) ** 2 for wi, e in zip(w, ests, strict=True))
        )

    return replace(
        ests[0],
        p_f=float(wsum("p_f")),
        std_error=float(wse("std_error")),
        dmean=wsum("dmean"),
        dmean_se=wse("dmean_se"),
        dscale=wsum("dscale"),
        dscale_se=wse("dscale_se"),
        dcov=float(wsum("dcov")),
        dcov_se=float(wse("dcov_se")),
        demax=float(wsum("demax")),
        demax_se=float(wse("demax_se")),
        seconds=sum(e.seconds for e in ests),
    )


#: Samples per chunk of a chunked ``"mc"`` region sensitivity (see :func:`region_sensitivity`).
DEFAULT_CHUNK_SAMPLES = 25_000
#: Poses per chunk of a chunked ``"exact"`` region sensitivity.
DEFAULT_CHUNK_POSES = 8


def _mc_chunk(payload):
    """One chunk of samples of the ``"mc"`` region sensitivity (module level: runs on workers)."""
    states, w, options = payload
    return mc_sensitivities(states, weights=w, **options)


def _exact_chunk(payload):
    """One chunk of poses of the ``"exact"`` region sensitivity: their estimates, in order."""
    states, options, first_seed = payload
    return [exact_sensitivities(ls, **{**options, "seed": first_seed + i}) for i, ls in enumerate(states)]


def _pooled(ests, start: float):
    """The estimate over the union of the chunks' samples, from each chunk's mean and
    standard error: ``n_c`` samples with mean ``m_c`` and ``se_c = sqrt(v_c / (n_c - 1))``
    hold the sums ``n_c m_c`` and the sums of squares ``n_c (v_c + m_c^2)``."""
    from dataclasses import replace

    n_c = np.array([e.n_samples for e in ests], dtype=float)
    n = float(n_c.sum())

    def pool(attr: str, se_attr: str):
        m = np.array([np.asarray(getattr(e, attr), dtype=float) for e in ests])
        se = np.array([np.asarray(getattr(e, se_attr), dtype=float) for e in ests])
        shape = (-1,) + (1,) * (m.ndim - 1)
        mean = np.tensordot(n_c, m, axes=1) / n
        sq = np.tensordot(n_c, se * se * (n_c - 1.0).reshape(shape) + m * m, axes=1) / n
        return mean, np.sqrt(np.maximum(sq - mean * mean, 0.0) / max(n - 1.0, 1.0))

    fields = {}
    for attr in ("p_f", "dmean", "dscale", "dcov", "demax"):
        mean, se = pool(attr, f"{attr}_se" if attr != "p_f" else "std_error")
        scalar = np.ndim(getattr(ests[0], attr)) == 0
        fields[attr] = float(mean) if scalar else mean
        fields[f"{attr}_se" if attr != "p_f" else "std_error"] = float(se) if scalar else se
    details = {**ests[0].details, "chunks": len(ests)}
    return replace(ests[0], **fields, n_samples=int(n), seconds=time.perf_counter() - start, details=details)


@dataclass(frozen=True)
class _Chunks:
    """How a region sensitivity runs in chunks: their size and where."""

    size: int
    executor: concurrent.futures.Executor | None = None
    client: Any = None  # a distributed.Client (untyped)

    @classmethod
    def of(cls, method: str, execution: Execution | None):
        """The chunking ``execution`` asks for, or None (one piece, in-process)."""
        from .._validate import integer

        if execution is None:
            return None
        if not isinstance(execution, Execution):
            raise InvalidParameterError(
                f"execution={execution!r} is not valid; valid: a pinclear.execution.Execution, or None"
            )
        execution.refuse_unused(
            "region_sensitivity",
            ("store", "store_spec", "progress"),
            "it keeps no results store and draws no bar",
        )
        size, executor, client = execution.chunk_size, execution.executor, execution.client
        if size is None and executor is None and client is None:
            return None
        default = DEFAULT_CHUNK_SAMPLES if method == "mc" else DEFAULT_CHUNK_POSES
        return cls(integer("chunk_size", default if size is None else size), executor, client)

    def _run(self, fn, payloads: dict) -> list:
        from ..execution import run_chunks

        outs: dict = {}
        name = "pinclear-sensitivity"
        run_chunks(fn, payloads, outs.__setitem__, executor=self.executor, client=self.client, name=name)
        return [outs[i] for i in range(len(payloads))]

    def mc(self, states, w, options):
        """The ``"mc"`` estimate from chunks of samples (spawned seeds), pooled."""
        from ..execution import ChunkPlan

        seed = options.get("seed")
        if seed is None:
            raise InvalidParameterError("a chunked region sensitivity needs seed= (an integer), not None")
        start = time.perf_counter()
        n = options.get("n_samples", DEFAULT_MC_SAMPLES)
        plan = ChunkPlan(n, self.size, seed=seed, seeds="spawn")
        payloads = {c.index: (states, w, {"seed": c.seed, "n_samples": c.size}) for c in plan.chunks()}
        pooled = _pooled(self._run(_mc_chunk, payloads), start)
        from dataclasses import replace

        return replace(pooled, seed=seed)

    def exact(self, states, options, seed: int) -> list:
        """The per-pose ``"exact"`` estimates (seeds ``seed + i``) from chunks of poses."""
        from ..execution import ChunkPlan

        plan = ChunkPlan(len(states), self.size, seed=None)
        payloads = {c.index: (states[c.start : c.stop], options, seed + c.start) for c in plan.chunks()}
        return [e for part in self._run(_exact_chunk, payloads) for e in part]
