"""Local and global indices: dexterity ``1/kappa(J)``, GCI and GRI (paper Eq. 15).

``GRI = int_w p_f dw / int_w dw`` is computed as the weighted average of ``p_f`` over
a region's quadrature points; ``GCI`` is the same average of the local dexterity
(CONVENTIONS section 7). :func:`gri` takes any sequence of limit states and weights,
so serial arms, closed chains or hand-built models all fit;
:func:`workspace_gri` goes from a :class:`~pinclear.workspace.Mechanism` and a
region to the indices.

Uncertainty of the GRI:

* sampling: with the batched Monte Carlo path the poses share their samples, and the
  standard error comes from batch means over blocks of samples (it accounts for the
  correlation between poses); with other methods the per-pose errors are combined as
  if fully correlated (``sum w_i se_i``, an upper bound when the poses share seeds);
* quadrature: ``|GRI - GRI_low|`` with the region's embedded lower-order rule.

``std_error`` combines the two in quadrature.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np

from .._validate import integer
from ..errors import BadRegionError, InvalidParameterError
from ..execution import IN_PROCESS, Execution
from ..execution.execution import refuse_execution_keywords
from ..loads import LoadedMechanism
from ..reliability import get_method
from .dexterity import (
    _normalised_weights,
    dexterity,
    gci,
    local_dexterities,
    local_dexterity,
    weighted_average,
)
from .gri_result import GriResult
from .pose_estimates import (
    EXACT_BATCH_TARGET_COV,
    _batched_estimates,
    _batched_exact_estimates,
    _ChunkedRun,
    _exact_batched,
    _pose_by_pose_estimates,
    _PoseEstimates,
    all_loaded,
    shares_screws,
)

__all__ = [
    "EXACT_BATCH_TARGET_COV",
    "GriResult",
    "dexterity",
    "gci",
    "gri",
    "local_dexterities",
    "local_dexterity",
    "weighted_average",
    "workspace_gri",
]


def gri(
    limit_states: Sequence,
    weights,
    *,
    weights_low=None,
    method: str = "mc",
    n_samples: int | None = None,
    seed: int | None = 0,
    batched: bool | None = None,
    dtype=np.float32,
    progress: Callable[[int], None] | None = None,
    volume: float | None = None,
    label: str = "",
    execution: Execution | None = None,
    **options,
) -> GriResult:
    """GRI of a set of poses given by their limit states and quadrature weights.

    Args:
        limit_states: One limit state per point (any object the chosen method accepts;
            the batched path needs :class:`~pinclear.limit_state.ClearanceLimitState`
            objects sharing a clearance model).
        weights: ``(P,)`` task-volume weights.
        weights_low: Weights of an embedded lower-order rule (quadrature error).
        method: Any registered reliability method the limit states support
            (:func:`pinclear.reliability.methods_for`; ``"mc"``, ``"exact"``, ``"form"``, ...;
            a method with ``pose_samples``, such as the control variate of nonlinear limit
            states, takes that many samples per pose without ``n_samples``).
        n_samples: Samples per pose for sampling methods (default 100 000 for
            ``"mc"``; the method's own default otherwise).
        seed: Seed, shared by all poses (common random numbers).
        batched: For ``"mc"``: evaluate all poses at once on common random numbers
            (:mod:`pinclear.reliability.batch`). Default: True for ``"mc"`` without extra
            options. ``"exact"`` without ``n_samples``, unchunked, with only the options
            ``target_cov``, ``max_samples``, ``rtol``, ``n_replicates``: all poses on shared
            angle points (:mod:`pinclear.reliability.exact.batch`; per-pose ``target_cov``
            default 0.05) unless ``batched=False``.
        dtype: Precision of the batched products (float32 or float64).
        progress: Called with a count of work done (batched: samples; else poses).
        volume: Region volume, recorded in the result.
        label: Region description, recorded in the result.
        execution: Where and how the chunks of poses run
            (:class:`~pinclear.execution.Execution`): its ``executor`` or ``client``
            (Dask) runs them, ``chunk_size`` is the poses per chunk (default 64 when
            chunked), ``store`` the directory of a results store
            (:class:`~pinclear.execution.ResultStore`) keeping each finished chunk so a
            rerun resumes from it, ``store_spec`` extra entries of the store's spec
            (robot and its file hash, ...), ``progress`` takes ``(chunks done, chunks)``.
            None: in-process, in one piece.
        **options: Passed to the reliability method.

    With an executor, a client, a chunk size or a store the poses are
    split into chunks (:class:`~pinclear.execution.ChunkPlan`), each chunk on the same
    seed (common random numbers as in one piece), and ``progress`` is called with
    ``(chunks done, chunks)``. The result is the same whatever runs the chunks and in
    whatever order they finish; ``details`` then counts ``n_chunks``,
    ``chunks_computed`` and ``chunks_resumed``.

    Raises:
        BadRegionError: no poses, or bad weights.
        ReliabilityError: unknown method, or mixed clearance models in a batch.
        StoreMismatchError: ``execution.store`` holds a run with another spec.
        OutputError: ``execution.store`` cannot be written.
        TypeError: an :class:`~pinclear.execution.Execution` field (``executor=``,
            ``store=``, ...) passed on its own instead of inside ``execution``.
    """
    refuse_execution_keywords("gri", options)
    start = time.perf_counter()
    n_samples = None if n_samples is None else integer("n_samples", n_samples)
    states = list(limit_states)
    if not states:
        raise BadRegionError("the region has no points: GRI needs at least one pose")
    w = _normalised_weights(weights, len(states))
    get_method(method)  # validates the name early
    execution = IN_PROCESS if execution is None else execution
    est = _estimates(
        states,
        w,
        method=method,
        batched=batched,
        n_samples=n_samples,
        seed=seed,
        dtype=dtype,
        progress=progress,
        options=options,
        execution=execution,
    )
    return _gri_result(
        est, states, weights, weights_low, w, method=method, volume=volume, label=label, start=start
    )


def _estimates(
    states,
    w,
    *,
    method,
    batched,
    n_samples,
    seed,
    dtype,
    progress,
    options,
    execution: Execution,
) -> _PoseEstimates:
    """Per-pose ``p_f`` by the path that fits: batched exact, chunked, batched MC, or pose by pose."""
    chunked = execution.distributed or execution.chunk_size is not None or execution.store is not None
    exact_batched = _exact_batched(method, batched, chunked, n_samples, options, states)
    if batched is None:
        # the batched kernel needs the linear structure; other limit states go pose by pose
        batched = (
            method == "mc" and not options and (shares_screws(states) or (not chunked and all_loaded(states)))
        )
    if batched and method != "mc" and not exact_batched:
        raise InvalidParameterError(
            f"batched evaluation exists for method 'mc' (and 'exact' with target_cov, not n_samples, "
            f"unchunked), not {method!r}"
        )
    if exact_batched:
        est = _batched_exact_estimates(states, w, seed=seed, options=options)
    elif chunked:
        run = _ChunkedRun(
            method=method,
            batched=bool(batched),
            n_samples=n_samples,
            seed=seed,
            dtype=np.dtype(dtype).name,
            options=dict(options),
            chunk_size=execution.chunk_size,
        )
        progress_of = execution.progress if execution.progress is not None else progress
        est = run.estimates(states, w, execution.with_(progress=progress_of))
    elif batched:
        est = _batched_estimates(states, w, n_samples=n_samples, seed=seed, dtype=dtype, progress=progress)
    else:
        est = _pose_by_pose_estimates(
            states, w, method=method, n_samples=n_samples, seed=seed, progress=progress, options=options
        )
    return est


def _gri_result(est, states, weights, weights_low, w, *, method, volume, label, start) -> GriResult:
    """The :class:`GriResult` of per-pose estimates, with the embedded rule's quadrature error."""
    quad = None
    if weights_low is not None:
        wl = np.asarray(weights_low, dtype=float).ravel()
        if wl.shape == w.shape and wl.sum() > 0.0:
            quad = abs(est.value - float(wl @ est.p_f) / float(wl.sum()))
    parts = [x for x in (est.sampling, quad) if x is not None]
    first = states[0]
    return GriResult(
        gri=est.value,
        std_error=math.sqrt(sum(x * x for x in parts)) if parts else None,
        sampling_std_error=est.sampling,
        sampling_error_kind=est.kind,
        quadrature_error=quad,
        method=method,
        n_points=len(states),
        n_samples=est.n_samples,
        seed=est.seed,
        e_max=float(first.e_max),
        component=str(first.component),
        p_f=np.asarray(est.p_f, dtype=float),
        p_f_std_error=np.asarray(est.std_error, dtype=float),
        weights=np.asarray(weights, dtype=float).ravel(),
        volume=volume,
        seconds=time.perf_counter() - start,
        label=label,
        warnings=est.warnings,
        details=dict(est.details),
    )


def workspace_gri(
    mechanism,
    region,
    *,
    method: str = "mc",
    n_samples: int | None = None,
    seed: int | None = 0,
    on_unreachable: str = "error",
    q_seed=None,
    with_gci: bool = True,
    dtype=np.float32,
    progress: Callable[[int], None] | None = None,
    execution: Execution | None = None,
    **options,
) -> GriResult:
    """GRI (and GCI) of a mechanism over a workspace region.

    Args:
        mechanism: A :class:`~pinclear.workspace.Mechanism` (e.g.
            :class:`~pinclear.workspace.SerialMechanism`).
        region: A region (:mod:`pinclear.workspace.regions`) or a ready
            :class:`~pinclear.workspace.Quadrature`.
        method: Reliability method for ``p_f``.
        n_samples: Samples per pose for sampling methods.
        seed: Seed shared by all poses.
        on_unreachable: ``"error"`` (default): raise when a point has no IK solution;
            ``"skip"``: average over the reachable points and report how many were left
            out.
        q_seed: Configuration selecting the IK branch.
        with_gci: Also compute the dexterity at every point and the GCI.
        dtype: Precision of the batched Monte Carlo.
        progress: Progress callback (see :func:`gri`).
        execution: Where and how the pose chunks run (see :func:`gri`; the inverse
            kinematics and the limit states are computed here).
        **options: Passed to the reliability method.

    Raises:
        BadRegionError: empty region, unreachable points (with ``"error"``), or
            weights that sum to zero.
        TypeError: an :class:`~pinclear.execution.Execution` field passed on its own
            instead of inside ``execution``.
    """
    refuse_execution_keywords("workspace_gri", options)
    if on_unreachable not in ("error", "skip"):
        raise InvalidParameterError(
            f"on_unreachable={on_unreachable!r} is not valid; valid: ['error', 'skip']"
        )
    n_samples = None if n_samples is None else integer("n_samples", n_samples)
    execution = IN_PROCESS if execution is None else execution
    start = time.perf_counter()
    t0 = time.perf_counter()
    quad, unreachable = _solved_quadrature(mechanism, region, on_unreachable, q_seed)
    timings = {"ik_seconds": time.perf_counter() - t0} if unreachable is not None else {}
    qs = quad.configurations
    t0 = time.perf_counter()
    # a loaded mechanism's limit_states runs the RNEA of all poses in one pass
    if isinstance(mechanism, LoadedMechanism):
        states = mechanism.limit_states(qs)
    else:
        states = [mechanism.limit_state_at(q) for q in qs]
    timings["limit_state_seconds"] = time.perf_counter() - t0
    dex = None
    gci_value = None
    if with_gci:
        dex = local_dexterities([mechanism.positioning_jacobian(q) for q in qs])
        gci_value = gci(dex, quad.weights)
    where = {"region": quad.label, "mechanism": getattr(mechanism, "name", "")}
    result = gri(
        states,
        quad.weights,
        weights_low=quad.weights_low,
        method=method,
        n_samples=n_samples,
        seed=seed,
        dtype=dtype,
        progress=progress,
        volume=quad.volume,
        label=quad.label,
        execution=execution.with_(store_spec={**where, **(execution.store_spec or {})}),
        **options,
    )
    return _with_workspace(result, mechanism, quad, unreachable, dex, gci_value, timings, start)


def _with_workspace(result, mechanism, quad, unreachable, dex, gci_value, timings, start) -> GriResult:
    """``result`` with the workspace facts: GCI, points, unreachable and near-singular poses."""
    qs = quad.configurations
    points = quad.points
    if points is None:
        points = np.array([mechanism.position(q) for q in qs])
    n_unreach = 0 if unreachable is None else len(unreachable)
    warnings = list(result.warnings)
    if n_unreach:
        warnings.insert(
            0,
            f"{n_unreach} region points had no IK solution and were left out; "
            "the average is over the reachable part only",
        )
    n_singular = sum(mechanism.near_singular(q) for q in qs)
    if n_singular:
        warnings.append(
            f"{n_singular} points are near a type II singularity (errors amplified without bound there)"
        )
    return replace(
        result,
        gci=gci_value,
        dexterity=dex,
        points=points,
        configurations=qs,
        n_unreachable=n_unreach,
        unreachable_points=unreachable if n_unreach else None,
        seconds=time.perf_counter() - start,
        warnings=tuple(warnings),
        details={**result.details, **timings},
    )


def _solved_quadrature(mechanism, region, on_unreachable: str, q_seed):
    """The region's quadrature with configurations (IK where it has only points), and the
    unreachable points (None when no IK ran).

    Raises:
        BadRegionError: unreachable points under ``"error"``, or none reachable.
    """
    from .regions import Quadrature

    if isinstance(region, Quadrature):
        quad = region
    elif getattr(region, "space", "task") == "joint":
        model = getattr(mechanism, "model", None)
        frame = getattr(mechanism, "frame", None)
        if model is None or frame is None:
            raise BadRegionError(
                "a joint-space region needs a mechanism with .model and .frame (a serial arm)"
            )
        quad = region.quadrature(model=model, data=model.createData(), frame=frame)
    else:
        quad = region.quadrature()
    if quad.configurations is not None:
        return quad, None
    points = quad.points
    if points is None:
        raise BadRegionError(f"region {quad.label!r} gives neither configurations nor points")
    ik = mechanism.configurations(points, q_seed=q_seed)
    if not ik.n_failed:
        return replace(quad, configurations=ik.configurations), points[:0]
    if on_unreachable == "error":
        raise BadRegionError(
            ik.failure_message() + "; shrink the region, or pass on_unreachable='skip' "
            "to average over the reachable points"
        )
    if not np.any(ik.success):
        raise BadRegionError(ik.failure_message() + "; no point of the region is reachable")
    ok = ik.success
    kept = Quadrature(
        weights=quad.weights[ok],
        points=points[ok],
        configurations=ik.configurations[ok],
        weights_low=None if quad.weights_low is None else quad.weights_low[ok],
        volume=None,
        label=quad.label,
    )
    return kept, points[~ok]
