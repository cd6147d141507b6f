"""Design sweeps: GRI and GCI along a one-parameter family of designs.

A family maps a parameter value to a mechanism and a region (link lengths are plain
parameters of the URDF generators in :mod:`pinclear.mechanisms.dh`). All designs share the
same random numbers (same seed): differences between designs are not sampling noise
of independent runs.
"""

from __future__ import annotations

import csv
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._io import atomic_path
from ..errors import InvalidParameterError
from ..workspace.indices import GriResult, workspace_gri

__all__ = ["SweepResult", "sweep"]


@dataclass(frozen=True)
class SweepResult:
    """GRI and GCI along a family of designs.

    Attributes:
        parameter: Name of the swept parameter.
        values: ``(K,)`` parameter values.
        designs: Per value, the design's named lengths (e.g. ``{"a2": .., "d4": ..}``).
        results: Per value, the :class:`~pinclear.workspace.indices.GriResult`.
        seconds: Wall time in [s].
    """

    parameter: str
    values: np.ndarray = field(repr=False)
    designs: tuple[dict, ...] = field(repr=False)
    results: tuple[GriResult, ...] = field(repr=False)
    seconds: float = 0.0

    @property
    def gri(self) -> np.ndarray:
        """``(K,)`` GRI per design."""
        return np.array([r.gri for r in self.results])

    @property
    def gri_std_error(self) -> np.ndarray:
        """``(K,)`` combined GRI uncertainty per design (NaN where unknown)."""
        return np.array([np.nan if r.std_error is None else r.std_error for r in self.results])

    @property
    def gci(self) -> np.ndarray:
        """``(K,)`` GCI per design."""
        return np.array([np.nan if r.gci is None else r.gci for r in self.results])

    def rows(self) -> list[dict]:
        """One dictionary per design: parameter, lengths, gri, gri_std_error, gci."""
        out = []
        for v, d, r in zip(self.values, self.designs, self.results, strict=True):
            row = {
                self.parameter: float(v),
                **{k: float(x) for k, x in d.items()},
                "gri": r.gri,
                "gri_std_error": r.std_error,
                "gci": r.gci,
            }
            out.append(row)
        return out

    def write_csv(self, path: str | Path, columns: Sequence[str] | None = None) -> Path:
        """Write :meth:`rows` as CSV (atomically)."""
        rows = self.rows()
        columns = list(columns or rows[0].keys())
        path = Path(path)
        with atomic_path(path) as tmp, tmp.open("w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=columns, extrasaction="ignore")
            writer.writeheader()
            for row in rows:
                writer.writerow({k: ("" if row.get(k) is None else repr(float(row[k]))) for k in columns})
        return path

    def to_dict(self) -> dict:
        """JSON-friendly dictionary."""
        return {"parameter": self.parameter, "rows": self.rows(), "seconds": self.seconds}


def sweep(
    parameter: str,
    values: Sequence[float],
    family: Callable[[float], tuple[object, object, dict]],
    *,
    method: str = "mc",
    n_samples: int | None = None,
    seed: int | None = 0,
    on_unreachable: str = "error",
    progress: Callable[[int], None] | None = None,
    **options,
) -> SweepResult:
    """GRI and GCI for each design of a family.

    Args:
        parameter: Name of the parameter (for tables).
        values: Parameter values.
        family: ``value -> (mechanism, region, lengths)``; raises
            :class:`~pinclear.errors.InvalidParameterError` for invalid values.
        method: As in :func:`~pinclear.workspace.indices.workspace_gri`.
        n_samples: As in :func:`~pinclear.workspace.indices.workspace_gri`.
        seed: As in :func:`~pinclear.workspace.indices.workspace_gri`; shared by all designs.
        on_unreachable: As in :func:`~pinclear.workspace.indices.workspace_gri`.
        **options: As in :func:`~pinclear.workspace.indices.workspace_gri`.
        progress: Called with the number of designs done.
    """
    vals = np.asarray(values, dtype=float).ravel()
    if vals.size == 0:
        raise InvalidParameterError(f"a sweep over {parameter!r} needs at least one value")
    if not np.all(np.isfinite(vals)):
        raise InvalidParameterError(f"sweep values of {parameter!r} must be finite: {vals.tolist()}")
    start = time.perf_counter()
    built = [family(float(v)) for v in vals]  # validate every design before any work
    results, designs = [], []
    for k, (mech, region, lengths) in enumerate(built):
        results.append(
            workspace_gri(
                mech,
                region,
                method=method,
                n_samples=n_samples,
                seed=seed,
                on_unreachable=on_unreachable,
                **options,
            )
        )
        designs.append(dict(lengths))
        if progress is not None:
            progress(k + 1)
    return SweepResult(
        parameter=parameter,
        values=vals,
        designs=tuple(designs),
        results=tuple(results),
        seconds=time.perf_counter() - start,
    )
