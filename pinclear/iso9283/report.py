"""The ISO 9283 study: both contact models side by side, fleet statistics, text and JSON.

:func:`iso9283` runs :func:`~pinclear.iso9283.simulate.simulate_fleet` for each contact
model on common random numbers and returns an :class:`Iso9283Report`. Summaries use the
first approach direction for ``AP`` and ``RP`` (the standard's unidirectional metrics;
every direction is in ``to_dict()["per_direction"]``) and every direction for ``vAP``;
*worst pose* is, per robot, the largest value over the poses (the figure a datasheet
quotes), then its fleet statistics. The per-joint breakdown is the fleet median of the
worst-pose metric with only that joint's clearance: the joint whose own ``AP`` is largest
makes the accuracy, the one whose own ``RP`` is largest the repeatability.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .._validate import choice
from ..errors import InvalidParameterError
from ..execution import Execution
from ..execution.execution import refuse_execution_keywords
from .metrics import fleet_statistics
from .poses import CommandedPoses
from .simulate import CONTACTS, Iso9283Result, simulate_fleet

__all__ = ["Iso9283Report", "iso9283"]

_METRICS = ("ap", "rp", "vap")


def _stats(values: np.ndarray) -> dict[str, float]:
    return {k: float(v) for k, v in fleet_statistics(values).items()}


def summarise(result: Iso9283Result) -> dict:
    """Fleet statistics [m] of one contact model: per pose, worst pose, per joint."""
    out: dict = {"per_pose": {}, "per_direction": {}, "worst_pose": {}}
    for k, label in enumerate(result.poses.labels):
        out["per_pose"][label] = {f"{m}_m": _stats(result.metric(m)[:, k]) for m in _METRICS}
    for d in range(result.approaches.shape[0]):
        out["per_direction"][f"approach_{d + 1}"] = {
            label: {f"{m}_m": _stats(result.metric(m, d)[:, k]) for m in ("ap", "rp")}
            for k, label in enumerate(result.poses.labels)
        }
    out["worst_pose"] = {f"{m}_m": _stats(result.worst_pose(m)) for m in _METRICS}
    if result.joint_ap is not None and result.joint_rp is not None:
        out["per_joint"] = {
            name: {
                "ap_m_median": float(np.median(result.joint_ap[:, :, 0, j].max(axis=1))),
                "rp_m_median": float(np.median(result.joint_rp[:, :, 0, j].max(axis=1))),
            }
            for j, name in enumerate(result.joint_names)
        }
    if result.light:
        out["lightly_loaded"] = dict(zip(result.poses.labels, result.light, strict=True))
    return out


@dataclass(frozen=True)
class Iso9283Report:
    """ISO 9283 metrics of a fleet under one or both contact models.

    Attributes:
        results: ``{contact: Iso9283Result}``.
        poses: The commanded poses.
        robot: Name of the mechanism, for reports.
    """

    results: dict[str, Iso9283Result] = field(repr=False)
    poses: CommandedPoses
    robot: str = ""

    def summary(self, contact: str) -> dict:
        """:func:`summarise` of one contact model."""
        return summarise(self.results[choice("contact", contact, list(self.results))])

    def to_dict(self) -> dict:
        """JSON-friendly report (SI units: keys say ``_m``)."""
        first = next(iter(self.results.values()))
        return {
            "robot": self.robot,
            "model": first.model,
            "cycles": first.cycles,
            "fleet": first.fleet,
            "seed": first.seed,
            "scale": first.scale,
            "approaches": first.approaches.tolist(),
            "poses": self.poses.to_dict(),
            "contacts": {c: summarise(r) for c, r in self.results.items()},
        }

    def text(self) -> str:
        """Plain-text tables in mm."""
        first = next(iter(self.results.values()))
        lines = [
            f"ISO 9283 {self.robot}: {first.fleet} robots x {first.cycles} cycles x "
            f"{first.approaches.shape[0]} approach directions, {first.model} model, seed {first.seed}"
            + (f", clearance scale {first.scale:g}" if first.scale != 1.0 else ""),
        ]
        if self.poses.cube_size is not None:
            c = ", ".join(f"{v:.3f}" for v in self.poses.cube_centre or ())
            lines.append(f"cube centre ({c}) m, size {self.poses.cube_size:.3f} m")
        lines.append("fleet median / 95th percentile [mm]; AP, RP from approach 1; vAP over all approaches")
        head = f"{'pose':<8}" + "".join(
            f"{c + ' ' + m:>20}" for c in self.results for m in ("AP", "RP", "vAP")
        )
        lines.append(head)
        rows = [*self.poses.labels, "worst"]
        sums = {c: summarise(r) for c, r in self.results.items()}
        for label in rows:
            cells = []
            for c in self.results:
                block = sums[c]["worst_pose"] if label == "worst" else sums[c]["per_pose"][label]
                for m in _METRICS:
                    s = block[f"{m}_m"]
                    cells.append(f"{1e3 * s['median']:>11.4f} / {1e3 * s['p95']:<6.4f}")
            lines.append(f"{label:<8}" + "".join(f"{x:>20}" for x in cells))
        for c, s in sums.items():
            if "per_joint" not in s:
                continue
            lines.append(f"{c}: worst-pose fleet median with only one joint's clearance [mm]")
            for name, v in s["per_joint"].items():
                ap_mm, rp_mm = 1e3 * v["ap_m_median"], 1e3 * v["rp_m_median"]
                lines.append(f"  {name:<24} AP {ap_mm:9.4f}   RP {rp_mm:9.4f}")
            pj = s["per_joint"]
            lines.append(
                f"  accuracy made by {max(pj, key=lambda k: pj[k]['ap_m_median'])}, repeatability by "
                f"{max(pj, key=lambda k: pj[k]['rp_m_median'])}"
            )
        if "loaded" in sums and sums["loaded"].get("lightly_loaded"):
            per_pose = sums["loaded"]["lightly_loaded"].values()
            seen = sorted({f"{j} {'/'.join(cs)}" for d in per_pose for j, cs in d.items()})
            lines.append("lightly loaded (random or approach-set direction): " + "; ".join(seen))
        return "\n".join(lines)


def iso9283(
    mechanism,
    poses: CommandedPoses,
    *,
    contacts: Sequence[str] = CONTACTS,
    load=None,
    robot: str = "",
    execution: Execution | None = None,
    **options,
) -> Iso9283Report:
    """ISO 9283 AP, RP and vAP of a fleet under each contact model (common random numbers).

    ``options`` go to :func:`~pinclear.iso9283.simulate.simulate_fleet` (``cycles``,
    ``fleet``, ``approaches``, ``model``, ``seed``, ``scale``, ``per_joint``); with an
    ``execution`` holding an ``executor`` (``concurrent.futures``) or a Dask ``client``
    the blocks of robots run there (:func:`~pinclear.iso9283.distributed.simulate_fleet_on`,
    the same numbers; its ``chunk_size`` and ``progress`` unused).

    Raises:
        InvalidParameterError: an unknown contact, or an ``execution`` with a results
            store (a fleet simulation keeps none).
        TypeError: an :class:`~pinclear.execution.Execution` field (``client=``, ...)
            passed on its own instead of inside ``execution``.
    """
    refuse_execution_keywords("iso9283", options)
    if execution is not None and execution.store is not None:
        raise InvalidParameterError(
            f"iso9283 keeps no results store: execution.store={str(execution.store)!r} is not valid; "
            "valid: an Execution without a store (its executor or client runs the blocks)"
        )
    results = {}
    for c in contacts:
        choice("contact", c, CONTACTS)
        if execution is None or not execution.distributed:
            results[c] = simulate_fleet(mechanism, poses, contact=c, load=load, **options)
        else:
            from .distributed import simulate_fleet_on

            results[c] = simulate_fleet_on(
                mechanism, poses, execution=execution, contact=c, load=load, **options
            )
    return Iso9283Report(results, poses, robot or getattr(mechanism, "name", ""))
