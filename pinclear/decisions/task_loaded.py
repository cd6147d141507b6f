"""A task under the loaded contact model (CONVENTIONS 9): motion, discontinuities, the path's ``p_f``.

- **Motion.** A trajectory with times ``t_i`` gives the joint velocities and
  accelerations the RNEA needs by finite differences (:func:`trajectory_motion`):
  ``numpy.gradient`` with ``edge_order=2``, i.e. second-order central differences at the
  inner poses (the three-point formula for uneven steps,
  ``v_i = (h_-^2 q_{i+1} - h_+^2 q_{i-1} + (h_+^2 - h_-^2) q_i) / (h_- h_+ (h_- + h_+))``)
  and second-order one-sided differences at the two ends; the accelerations are the
  same differences of the velocities. Both are exact on a quadratic path.
- **Discontinuities.** Where a joint's load component changes sign between consecutive
  poses its contact flips to the other side of the clearance and the error jumps
  (:func:`pinclear.loads.find_discontinuities`): the pose index, joint, component and
  jump [m or rad] are reported.
- **The path's p_f.** Each pose's clearance directions are set by its own load, so the
  poses do not share one screw draw: the Monte Carlo pass draws the normals once per
  sample for the whole path (the ``"fixed"`` assumption: one robot): the sizes and the
  angles (``5 n + n_a``), and one sign normal per (joint, axial component) that is light
  at some pose, shared by the poses where it is light; it evaluates every pose's own
  loaded error. Across a
  discontinuity the error of the next pose is that of the flipped contact, so the jump is
  in the union. The importance sampling of the union (:mod:`.task_rare`) assumes the
  random model's shared screws and is not used.
"""

from __future__ import annotations

import numpy as np

from ..errors import InvalidParameterError, ReliabilityError

__all__ = ["check_loaded_model", "count_loaded", "loaded_task_states", "trajectory_motion"]

#: Elements of the per-chunk error array (memory bound).
_ELEMENTS = 4_000_000


def trajectory_motion(times, qs) -> tuple[np.ndarray, np.ndarray]:
    """Joint velocities and accelerations ``(P, nv)`` of a timed path (see the module).

    Args:
        times: ``(P,)`` strictly increasing times [s].
        qs: ``(P, nq)`` configurations (one entry per DoF: revolute or prismatic joints).

    Raises:
        InvalidParameterError: fewer than three poses, times not strictly increasing or
            not finite, or a shape mismatch.
    """
    t = np.asarray(times, dtype=float).ravel()
    q = np.atleast_2d(np.asarray(qs, dtype=float))
    if t.size != q.shape[0]:
        raise InvalidParameterError(f"{t.size} times for {q.shape[0]} poses; give one time per pose")
    if t.size < 3:
        raise InvalidParameterError(
            f"a timed path needs at least 3 poses for second-order differences; got {t.size}"
        )
    ok = np.isfinite(t) & np.r_[True, np.diff(t) > 0.0]
    if not np.all(ok):
        bad = int(np.flatnonzero(~ok)[0])
        raise InvalidParameterError(
            f"times must be finite and strictly increasing [s]; time {bad} is {float(t[bad])!r}"
        )
    v = np.gradient(q, t, axis=0, edge_order=2)
    a = np.gradient(v, t, axis=0, edge_order=2)
    return v, a


def loaded_task_states(loaded, configurations, times=None):
    """The loaded limit states of a path and its discontinuities.

    Args:
        loaded: A :class:`~pinclear.loads.LoadedMechanism`.
        configurations: ``(P, nq)`` configurations (closed chains: what ``pose`` takes).
        times: ``(P,)`` times [s]: the velocities and accelerations of the path
            (:func:`trajectory_motion`) load the joints and set the approach sides;
            None: the load spec's (statics by default).

    Returns:
        ``(states, discontinuities)``: a list of
        :class:`~pinclear.loads.LoadedLimitState` and a
        :class:`~pinclear.loads.Discontinuities`.
    """
    from ..loads import find_discontinuities

    qs = np.stack([np.asarray(loaded.pose(q).q, dtype=float) for q in np.atleast_2d(configurations)])
    motion = None
    if times is not None:
        model = loaded.model
        if model.nq != model.nv:
            raise InvalidParameterError(
                f"a timed path differentiates the configuration: it needs nq == nv; the model has "
                f"nq={model.nq}, nv={model.nv}"
            )
        motion = trajectory_motion(times, qs)
    states = loaded.limit_states(qs, motion=motion)
    wrenches = loaded.wrenches(qs, motion)
    return states, find_discontinuities(loaded, qs, wrenches=wrenches)


def check_loaded_model(states, method_name: str = "task") -> None:
    """Raise unless the loaded poses share one clearance model, ``e_max`` and component
    (their directions and random signs may differ: they are each pose's own)."""
    from ..reliability.batch_loaded import loaded_model_differs

    for k, ls in enumerate(states[1:], start=1):
        if loaded_model_differs(ls, states[0]):
            raise ReliabilityError(
                f"limit state {k} differs from limit state 0 in its contact model, clearance model, "
                f"e_max or component; {method_name} needs one of each"
            )


def count_loaded(states, n_samples: int, gen: np.random.Generator, dtype):
    """Union failures, per-pose failures and packed failure patterns of a loaded path
    (the ``fixed`` assumption: one draw of the sizes, the angles and the random signs
    for the whole path; a light axial component's sign normal is shared by every pose
    where that component is light)."""
    first = states[0]
    res = first.clearances
    base = 5 * res.n_joints + len(res.actuated_names)
    keys = sorted({(int(j), int(c)) for ls in states for j, c in ls.contact.sign_components})
    slot = {key: base + k for k, key in enumerate(keys)}
    cols = [
        np.r_[np.arange(base), [slot[(int(j), int(c))] for j, c in ls.contact.sign_components]]
        for ls in states
    ]
    cols = [c.astype(int) for c in cols]
    npose = len(states)
    e2 = first.e_max**2
    chunk = max(256, min(8192, _ELEMENTS // (3 * npose)))
    union = 0
    per = np.zeros(npose, dtype=np.int64)
    bits = []
    done = 0
    while done < n_samples:
        k = min(chunk, n_samples - done)
        shared = gen.standard_normal((k, base + len(keys)))
        fail = np.empty((k, npose), dtype=bool)
        for p, ls in enumerate(states):
            err = ls.errors(shared[:, cols[p]]).astype(dtype)
            fail[:, p] = np.einsum("ki,ki->k", err, err) > e2
        union += int(np.count_nonzero(fail.any(axis=1)))
        per += np.count_nonzero(fail, axis=0)
        bits.append(np.packbits(fail, axis=1))
        done += k
    return union, per, bits, done
