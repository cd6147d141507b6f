"""Optimal design: the link lengths that minimise the GRI (or maximise the GCI under a GRI cap).

Design variables (a study file's ``[design.variables]``, see ``docs/decisions.md``):

- the paper's 3R family (``family = "paper_3r"``): ``t`` with ``a2 + d4`` fixed
  (:mod:`pinclear.paper.family`); its region is the design's own torus part (Eq. 18,
  :func:`pinclear.paper.torus.paper_3r_torus`) unless ``[region]`` fixes one;
- the 5R's ``L1, L2, L3`` (``family = "paper_5r"``, over a fixed box or
  ``region = "miw"``) and the CPM's ``l1, l2`` (``family = "paper_cpm"``, fixed box), with
  the sum fixed by a linear equality (:mod:`pinclear.decisions.families`);
- any URDF: joint-origin offsets ``name = { joint = "elbow_joint", origin = "xyz[0]",
  bounds = [0.3, 0.5] }`` written into a copy of the ``pin.Model``'s
  ``jointPlacements`` (no re-parsing), over a fixed ``[region]``.

Objective: ``"gri"`` (minimise), ``"gci"`` (maximise GCI subject to ``GRI <= max_gri``)
or ``"weighted"`` (minimise ``w_gri GRI - w_gci GCI``). Linear equality constraints
``[[design.equality]] coefficients = {a = 1, b = 1}, value = 0.25``.

Common random numbers: one set of clearance-angle samples shared by every point of
every design, and the conditional Gaussian tail averaged over them
(:mod:`pinclear.decisions.crn`), so the GRI is a smooth function of the design (the
region's nodes move smoothly with the lengths, and IK follows one branch from a fixed
seed). One variable: bounded Brent (``minimize_scalar``); several: SLSQP with
forward differences. The optimum is re-estimated with the exact method at a fresh seed.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, cast

import numpy as np
import pinocchio as pin
from scipy.optimize import minimize, minimize_scalar

from ..clearance import ClearanceSpec
from ..errors import BadRegionError, InvalidParameterError
from ..execution import IN_PROCESS, Execution
from ..workspace.indices import gci, local_dexterities, workspace_gri
from .crn import AngleSamples
from .optimization_result import OptimizationResult

if TYPE_CHECKING:
    from ..mechanisms import Mechanism
    from ..workspace.regions import Region

#: ``values -> (mechanism, region)`` of a design study.
Builder = Callable[[Sequence[float] | np.ndarray], "tuple[Mechanism, Region]"]

__all__ = [
    "DEFAULT_MAX_ITERATIONS",
    "DesignVariable",
    "OptimizationResult",
    "design_builder",
    "design_objective",
    "optimize",
]

OBJECTIVES = ("gri", "gci", "weighted")
#: Optimiser iterations allowed by default (Brent or SLSQP).
DEFAULT_MAX_ITERATIONS = 100


@dataclass(frozen=True)
class DesignVariable:
    """One design variable.

    Attributes:
        name: Its name in the study.
        bounds: ``(low, high)`` in [m].
        joint: Joint whose origin it sets (URDF variables), or None (family parameter).
        axis: Index 0, 1, 2 of ``xyz`` in the joint origin.
        start: Starting value (default: the middle of the bounds).
    """

    name: str
    bounds: tuple[float, float]
    joint: str | None = None
    axis: int = 0
    start: float | None = None

    @classmethod
    def from_table(cls, name: str, table: Mapping) -> DesignVariable:
        unknown = sorted(set(table) - {"bounds", "joint", "origin", "start"})
        if unknown:
            raise InvalidParameterError(
                f"[design.variables] {name}: unknown key {unknown[0]!r}; valid: bounds, joint, origin, start"
            )
        b = table.get("bounds")
        if not (isinstance(b, (list, tuple)) and len(b) == 2 and all(isinstance(v, (int, float)) for v in b)):
            raise InvalidParameterError(f"[design.variables] {name}: bounds={b!r} must be [low, high]")
        if not (math.isfinite(b[0]) and math.isfinite(b[1]) and b[0] < b[1]):
            raise InvalidParameterError(f"[design.variables] {name}: bounds={b!r} must be finite, low < high")
        axis = 0
        if "joint" in table:
            origin = table.get("origin", "")
            valid = {f"xyz[{k}]": k for k in range(3)}
            if origin not in valid:
                raise InvalidParameterError(
                    f"[design.variables] {name}: origin={origin!r} is not valid; valid: {sorted(valid)}"
                )
            axis = valid[origin]
        start = table.get("start")
        return cls(name, (float(b[0]), float(b[1])), table.get("joint"), axis, start)


def design_builder(study: Mapping, variables: Sequence[DesignVariable]):
    """``values -> (mechanism, region)`` for the study's design variables."""
    from ..mechanisms import load_mechanism
    from ..mechanisms.serial import SerialMechanism

    design = study.get("design", {})
    fixed_region = study.get("region")
    region = None
    if fixed_region is not None:
        from ..workspace.regions_table import region_from_table

        region = region_from_table(fixed_region)
    e_max = study.get("e_max", 1e-3)
    if design.get("family") is not None:
        from .families import family_builder

        return family_builder(design, variables, region, e_max)
    if region is None:
        raise BadRegionError("a URDF design study needs a fixed [region]")
    # a URDF design is a serial arm
    base = cast(SerialMechanism, load_mechanism(study["robot"], frame=study.get("frame"), e_max=e_max))
    for v in variables:
        if v.joint is None or not base.model.existJointName(v.joint):
            raise InvalidParameterError(
                f"design variable {v.name!r}: joint={v.joint!r} is not a joint of the model"
            )

    def build_urdf(values):
        model = pin.Model(base.model)
        for v, x in zip(variables, values, strict=True):
            jid = model.getJointId(v.joint)
            placement = model.jointPlacements[jid].copy()
            placement.translation[v.axis] = float(x)
            model.jointPlacements[jid] = placement
        return SerialMechanism(
            model, base.frame, clearance=base.clearance, e_max=e_max, name="design"
        ), region

    return build_urdf


def _estimate_poses(states, samples: AngleSamples) -> list:
    """``(p_f, std_error)`` of each limit state on the shared angle samples (runs on workers)."""
    return [samples.estimate(ls) for ls in states]


@dataclass(frozen=True)
class _Objective:
    """Objective on common random numbers (fixed angle samples, fixed IK seed).

    ``execution``: with an executor or Dask client the poses of each design are
    estimated in chunks there (the design is built and solved here); each pose's
    numbers are the same as in-process.
    """

    build: Builder
    samples: AngleSamples
    kind: str
    max_gri: float | None
    weights: tuple[float, float]
    execution: Execution = field(default=IN_PROCESS, compare=False, repr=False)

    def _pose_estimates(self, mech, configurations) -> np.ndarray:
        states = [mech.limit_state_at(q) for q in configurations]
        ex = self.execution
        if not ex.distributed:
            return np.array(_estimate_poses(states, self.samples))
        from ..execution import ChunkedItems

        chunks = ChunkedItems(
            states, ex.chunk_size, executor=ex.executor, client=ex.client, name="optimize", keep=False
        )
        return np.array(chunks.map(_estimate_poses, self.samples))

    def indices(self, values) -> tuple[float, float, float]:
        """``(gri, gri_std_error, gci)`` of the design ``values``."""
        mech, region = self.build(values)
        quad = region.quadrature()
        ik = mech.configurations(cast(np.ndarray, quad.points))  # a task region: points to solve
        if ik.n_failed:
            raise BadRegionError(ik.failure_message() + f" (design {list(values)})")
        w = quad.weights / quad.weights.sum()
        est = self._pose_estimates(mech, ik.configurations)
        dex = local_dexterities([mech.positioning_jacobian(q) for q in ik.configurations])
        return (
            float(w @ est[:, 0]),
            float(np.sqrt(np.sum((w * est[:, 1]) ** 2))),
            float(gci(dex, quad.weights)),
        )

    def value(self, gri_value: float, gci_value: float) -> float:
        if self.kind == "gri":
            return gri_value
        if self.kind == "gci":
            return -gci_value
        return self.weights[0] * gri_value - self.weights[1] * gci_value


def design_objective(study: Mapping, *, execution: Execution = IN_PROCESS) -> _Objective:
    """The objective :func:`optimize` minimises, on the study's common random numbers.

    ``design_objective(study).indices(values)`` is ``(gri, gri_std_error, gci)`` of the
    design ``values`` (in ``[design.variables]`` order) and ``.value(gri, gci)`` the
    objective; the same numbers for the same study, so a brute-force grid of it is the
    optimiser's own landscape.

    ``execution``: as for :func:`optimize`.

    Raises:
        InvalidParameterError, BadRegionError: bad study tables.
    """
    variables, kind, max_gri, weights = _parse(study)
    build = design_builder(study, variables)
    seed = int(study.get("seed", 0))
    mech0, _ = build([v.start if v.start is not None else sum(v.bounds) / 2 for v in variables])
    n_angles = mech0.limit_state_at(mech0.pose().q).clearances.n_joints
    samples = AngleSamples.nominal(int(study.get("samples", 256)), n_angles, np.random.default_rng(seed))
    return _Objective(build, samples, kind, max_gri, weights, execution)


def _parse(study: Mapping):
    design = study.get("design")
    if not isinstance(design, Mapping):
        raise InvalidParameterError("the study has no [design] table")
    table = design.get("variables")
    if not isinstance(table, Mapping) or not table:
        raise InvalidParameterError("[design.variables] must name at least one variable")
    variables = [DesignVariable.from_table(k, v) for k, v in table.items()]
    if design.get("family") == "paper_3r":
        _check_3r_family(design, variables)
    kind = design.get("objective", "gri")
    if kind not in OBJECTIVES:
        raise InvalidParameterError(f"objective={kind!r} is not valid; valid: {list(OBJECTIVES)}")
    max_gri = design.get("max_gri")
    if kind == "gci" and not (isinstance(max_gri, (int, float)) and 0 < max_gri < 1):
        raise InvalidParameterError(f'objective "gci" needs max_gri in (0, 1); got {max_gri!r}')
    w = design.get("weights", {"gri": 1.0, "gci": 0.0})
    return variables, kind, max_gri, (float(w.get("gri", 1.0)), float(w.get("gci", 0.0)))


def _check_3r_family(design: Mapping, variables) -> None:
    """``total`` (``a2 + d4`` [m]) > 0 and every ``t`` bound inside ``(0, sqrt(2) total)``."""
    total = design.get("total", 0.25)
    if (
        isinstance(total, bool)
        or not isinstance(total, (int, float))
        or not (math.isfinite(total) and total > 0)
    ):
        raise InvalidParameterError(
            f"[design] total={total!r} (a2 + d4 of the paper_3r family) must be a length > 0 [m]"
        )
    t_max = math.sqrt(2.0) * total
    for v in variables:
        lo, hi = v.bounds
        if not (0.0 < lo and hi < t_max):
            raise InvalidParameterError(
                f"[design.variables] {v.name}: bounds=[{lo:g}, {hi:g}] must lie inside (0, {t_max:.6g}) [m] "
                f"for total = {total:g} (t = sqrt(2) a2 and d4 = total - a2 both positive)"
            )


def _equalities(design: Mapping, variables) -> list[dict]:
    out = []
    names = [v.name for v in variables]
    for row in design.get("equality", []):
        coef = row.get("coefficients", {})
        bad = sorted(set(coef) - set(names))
        if bad:
            raise InvalidParameterError(f"equality names {bad[0]!r}, not a design variable; valid: {names}")
        a = np.array([float(coef.get(n, 0.0)) for n in names])
        b = float(row.get("value", 0.0))
        out.append({"type": "eq", "fun": lambda x, a=a, b=b: a @ x - b, "jac": lambda x, a=a: a})
    return out


class _Recorder:
    """Records every evaluation (values, objective, gri, gci, std error)."""

    def __init__(self, objective: _Objective):
        self.objective = objective
        self.progress: Callable[..., None] | None = objective.execution.progress
        self.rows: list[list[float]] = []
        self.cache: dict[bytes, tuple[float, float, float]] = {}

    def indices(self, x) -> tuple[float, float, float]:
        x = np.atleast_1d(np.asarray(x, float))
        key = x.tobytes()
        if key not in self.cache:
            g, se, c = self.objective.indices(x)
            self.cache[key] = (g, se, c)
            self.rows.append([*x.tolist(), self.objective.value(g, c), g, c])
            if self.progress is not None:
                self.progress(len(self.rows), None)
        return self.cache[key]

    def __call__(self, x) -> float:
        g, _, c = self.indices(x)
        return self.objective.value(g, c)


@dataclass(frozen=True)
class _Family:
    """``t -> (mechanism, region, {})`` of a one-variable design builder (for the sweep)."""

    build: Builder

    def __call__(self, t: float):
        return (*self.build([t]), {})


def _sweep(study, build, objective: _Objective, variables, n_values: int, seed: int) -> dict:
    """Brute-force sweep of the 3R family with :func:`pinclear.design.sweep` (batched MC;
    one design per chunk on the objective's executor or cluster, if any)."""
    from ..design.sweep import sweep

    lo, hi = variables[0].bounds
    where = Execution(executor=objective.execution.executor, client=objective.execution.client)
    res = sweep(
        "t",
        np.linspace(lo, hi, n_values),
        _Family(build),
        method="mc",
        n_samples=int(study.get("sweep_samples", 20_000)),
        seed=seed,
        execution=where,
    )
    rows = [
        {"t": float(t), "gri": float(g), "gci": float(c), "objective": objective.value(float(g), float(c))}
        for t, g, c in zip(res.values, res.gri, res.gci, strict=True)
    ]
    best = min(rows, key=lambda r: r["objective"])
    return {
        "rows": rows,
        "best": best,
        "seconds": res.seconds,
        "n_samples": int(study.get("sweep_samples", 20_000)),
    }


def optimize(
    study: Mapping,
    *,
    sweep_values: int = 15,
    compare_sweep: bool = True,
    max_iterations: int = DEFAULT_MAX_ITERATIONS,
    execution: Execution = IN_PROCESS,
) -> OptimizationResult:
    """Optimise the design a study file describes (see the module docstring).

    Study keys used: ``robot``, ``frame``, ``e_max``, ``seed`` (common random numbers),
    ``samples`` (angle samples shared by all points; default 256), ``verify_samples``
    (exact-method re-estimate per point; default 1024), ``[design]``, optional ``[region]``.

    ``max_iterations``: the optimiser's iteration budget. With an ``execution`` holding
    an executor (a ``concurrent.futures.Executor``) or a client (a ``distributed.Client``),
    each design the optimiser asks for is built and solved here and its poses are
    estimated in chunks of ``chunk_size`` there (default: one chunk per worker thread);
    the exact verification runs in chunks of poses and the comparison sweep one design
    per chunk. The result is the same, bit for bit, as in-process.
    ``execution.progress(evaluations, None)`` is called after each new design.

    Returns:
        The optimum; ``result.converged`` is False (``result.failure`` says why) when
        the optimiser did not converge or the optimum's objective is not below the
        starting design's.

    Raises:
        InvalidParameterError, BadRegionError: bad study tables, unreachable points.
    """
    start = time.perf_counter()
    variables, kind, max_gri, _ = _parse(study)
    if isinstance(max_iterations, bool) or not isinstance(max_iterations, int) or max_iterations < 1:
        raise InvalidParameterError(f"max_iterations={max_iterations!r} must be an integer >= 1")
    objective = design_objective(study, execution=execution)
    build, seed = objective.build, int(study.get("seed", 0))
    rec = _Recorder(objective)
    x0 = np.array([v.start if v.start is not None else sum(v.bounds) / 2 for v in variables])
    bounds = [v.bounds for v in variables]
    cons = _equalities(study["design"], variables)
    if kind == "gci":
        cons.append({"type": "ineq", "fun": lambda x: max_gri - rec.indices(x)[0]})
    start_value = rec(x0)  # the baseline the optimum must beat
    if len(variables) == 1 and not cons:
        sol = minimize_scalar(
            rec, bounds=bounds[0], method="bounded", options={"xatol": 1e-4, "maxiter": max_iterations}
        )
        x, success, message = np.atleast_1d(sol.x), bool(sol.success), str(sol.message)
    else:
        options = {"eps": 1e-4, "maxiter": max_iterations}
        sol = minimize(rec, x0, method="SLSQP", bounds=bounds, constraints=cons, options=options)
        x, success, message = sol.x, bool(sol.success), str(sol.message)
    g, se, c = rec.indices(x)
    failure = None
    if not success:
        failure = f"the optimiser did not converge ({message})"
    elif not objective.value(g, c) < start_value:
        failure = (
            f"objective {objective.value(g, c):.4g} is not below the starting design's {start_value:.4g}"
        )
    where = Execution(executor=execution.executor, client=execution.client)
    mech, region = build(x)
    n_verify = int(study.get("verify_samples", 1024))
    ver = workspace_gri(mech, region, method="exact", n_samples=n_verify, seed=seed + 1, execution=where)
    verification = {
        "gri": ver.gri,
        "gri_std_error": ver.std_error,
        "gci": ver.gci,
        "seed": seed + 1,
        "n_samples": n_verify,
    }
    sweep_out = None
    if compare_sweep and study["design"].get("family") == "paper_3r":
        sweep_out = _sweep(study, build, objective, variables, sweep_values, seed)
    return OptimizationResult(
        variables={v.name: float(xi) for v, xi in zip(variables, x, strict=True)},
        objective=objective.value(g, c),
        gri=g,
        gci=c,
        gri_std_error=se,
        verification=verification,
        n_evaluations=len(rec.rows),
        history=np.array(rec.rows),
        names=tuple(v.name for v in variables),
        sweep=sweep_out,
        success=success,
        message=message,
        seconds=time.perf_counter() - start,
        start_objective=start_value,
        failure=failure,
        frame=mech.frame_name,
        clearance=(mech.clearance or ClearanceSpec()).to_dict(),
    )
