"""Helpers shared by the paper's studies: settings, p_f over poses, GRI, files, figures."""

from __future__ import annotations

import csv
import json
import math
import sys
import warnings
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..._io import atomic_path, save_figure, write_text_atomic
from ...clearance import ClearanceSpec
from ...errors import InvalidParameterError
from ...mechanisms.closed.propagation import closed_limit_state
from ...plots.style import FigureMeta
from ...reliability import METHODS, estimate
from ...reliability.mc import monte_carlo, monte_carlo_batch

#: Methods whose result carries a sample count.
SAMPLING = tuple(name for name, info in METHODS.items() if info.sampling)


@dataclass(frozen=True)
class StudySettings:
    """What a ``pinclear paper`` run computes: recorded in every output.

    Attributes:
        quick: Coarse grids.
        samples: Samples per pose of the sampling methods.
        seed: The seed.
        method: Reliability method of the maps (None: the study's default).
        e_max: Admissible error [m].
        clearance: The clearance spec (``--clearances``, ``--cov``, ``--sigma-q``).
        clearances: Where the spec came from (``"paper"`` or the TOML path).
        rule: Closed-chain propagation rule.
        model: Error model (``"linear"`` or ``"nonlinear"``).
    """

    quick: bool
    samples: int
    seed: int
    method: str | None
    e_max: float
    clearance: ClearanceSpec
    clearances: str
    rule: str
    model: str

    @property
    def cov(self) -> float:
        """The clearance parameters' cov (the default joint's)."""
        return float(self.clearance.default.cov)

    def meta(
        self, robot: str, *, method: str | None = None, samples: int | None = None, **changes
    ) -> FigureMeta:
        """The :class:`~pinclear.plots.style.FigureMeta` of a figure of this run."""
        m = method or self.method or "mc"
        n = samples if samples is not None else self.samples
        fields: dict[str, Any] = dict(
            robot=robot,
            method=m,
            samples=n if m in SAMPLING else None,
            e_max=self.e_max,
            cov=self.cov,
            rule=self.rule,
            model=self.model,
            clearances=self.clearances,
            sigma_q=self.clearance.sigma_q or None,
            seed=self.seed,
        )
        fields.update(changes)
        return FigureMeta(**fields)

    def record(self) -> dict:
        """The settings as recorded in summary.json."""
        return {
            "quick": self.quick,
            "samples": self.samples,
            "seed": self.seed,
            "method": self.method,
            "e_max": self.e_max,
            "cov": self.cov,
            "rule": self.rule,
            "model": self.model,
            "clearances": self.clearances,
            "clearance_spec": self.clearance.to_dict(),
        }


def settings_from_args(args, *, quick_samples: int, samples: int, rule: str = "closure") -> StudySettings:
    """The :class:`StudySettings` of a ``pinclear paper`` invocation (absent options: defaults).

    Raises:
        InvalidParameterError: a bad ``cov``, ``e_max`` or ``sigma_q``.
    """
    from ...clearance import load_clearance_toml

    quick = bool(getattr(args, "quick", False))
    path = getattr(args, "clearances", None)
    spec = load_clearance_toml(path) if path else ClearanceSpec()
    cov = getattr(args, "cov", None)
    if cov is not None:
        if not (math.isfinite(cov) and cov >= 0):
            raise InvalidParameterError(f"cov={cov!r} must be a finite number >= 0")
        spec = spec.with_cov(cov)
    sigma_q = getattr(args, "sigma_q", None)
    if sigma_q is not None:
        if not (math.isfinite(sigma_q) and sigma_q >= 0):
            raise InvalidParameterError(f"sigma_q={sigma_q!r} must be a finite number >= 0 [m or rad]")
        spec = replace(spec, sigma_q=float(sigma_q))
    e_max = getattr(args, "e_max", None)
    e_max = 1e-3 if e_max is None else e_max
    if not (math.isfinite(e_max) and e_max > 0):
        raise InvalidParameterError(f"e_max={e_max!r} must be a positive number [m]")
    return StudySettings(
        quick=quick,
        samples=int(getattr(args, "samples", None) or (quick_samples if quick else samples)),
        seed=int(getattr(args, "seed", 0) or 0),
        method=getattr(args, "method", None),
        e_max=float(e_max),
        clearance=spec,
        clearances=str(path) if path else "paper",
        rule=getattr(args, "rule", None) or rule,
        model=getattr(args, "model", None) or "linear",
    )


def _limit_states(mech, qs, rule, clearance, e_max, model):
    """Limit states at ``qs`` under ``rule`` and ``model``."""
    if model == "nonlinear":
        from ...mechanisms.load import load_mechanism
        from ...mechanisms.nonlinear import with_model

        m = with_model(load_mechanism(mech, clearance=clearance, e_max=e_max, rule=rule), "nonlinear")
        return [m.limit_state_at(q) for q in qs]
    data = mech.data()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return [closed_limit_state(mech, data, q, clearance, rule=rule, e_max=e_max) for q in qs]


def pf_over(mech, qs, *, rule, samples, seed, method=None, clearance=None, e_max=1e-3, model="linear"):
    """``(p_f, se)`` arrays over assembled configurations ``qs`` (list)."""
    clearance = clearance or ClearanceSpec()
    lss = _limit_states(mech, qs, rule, clearance, e_max, model)
    if not lss:
        return np.zeros(0), np.zeros(0)
    if model == "nonlinear":  # the exact kinematics: plain MC or the control variate
        res = [estimate(ls, method or "mc", n_samples=samples, seed=seed) for ls in lss]
    elif rule == "closure" and method in (None, "mc"):
        res = monte_carlo_batch(lss, n_samples=samples, seed=seed)
    elif method in (None, "mc"):
        res = [monte_carlo(ls, n_samples=samples, seed=seed) for ls in lss]
    else:
        opts = {"n_samples": samples} if method in ("mc", "is") else {}
        res = [estimate(ls, method, seed=seed, **opts) for ls in lss]
    pf = np.array([r.p_f for r in res])
    se = np.array([r.std_error if r.std_error is not None else math.nan for r in res])
    return pf, se


def gri_of(pf, se):
    """Volume average (equal task-space weights) and a conservative standard error.

    With common random numbers the per-point estimates are positively correlated, so
    the mean of the standard errors (perfect correlation) bounds the GRI's error.
    """
    from ...workspace.indices import weighted_average

    if len(pf) == 0:
        return math.nan, math.nan
    equal = np.ones(len(pf))  # the task grid's cells have equal areas
    return weighted_average(pf, equal), weighted_average(se, equal)


def header_lines(meta: FigureMeta | None) -> list[str]:
    """The ``# key: value`` comment lines that open a study's CSV file."""
    if meta is None:
        return []
    return [f"# {k}: {v}" for k, v in meta.to_dict().items() if v is not None]


def write_csv(path: Path, header, rows, meta: FigureMeta | None = None) -> None:
    """A CSV whose first lines (``#``) record the settings that produced it."""
    with atomic_path(path) as tmp, tmp.open("w", newline="") as fh:
        for line in header_lines(meta):
            fh.write(line + "\n")
        w = csv.writer(fh)
        w.writerow(header)
        for r in rows:
            w.writerow([f"{v:.6g}" if isinstance(v, float) else v for v in r])


def save_fig(fig, path: Path) -> None:
    save_figure(fig, path, dpi=110, bbox_inches="tight")


def prepend_header(path: Path, meta: FigureMeta) -> None:
    """Prepend the settings' comment lines to a CSV written by another writer."""
    from ..._io import write_text_atomic

    text = Path(path).read_text()
    write_text_atomic(path, "\n".join(header_lines(meta)) + "\n" + text)


def read_csv(path: Path) -> list[dict]:
    """Rows of a study CSV (its ``#`` comment lines skipped)."""
    with Path(path).open() as fh:
        return list(csv.DictReader(line for line in fh if not line.startswith("#")))


def write_summary(out_dir: Path, summary: dict) -> None:
    """``summary.json`` in ``out_dir``, indented, numpy scalars as floats, written whole."""
    write_text_atomic(out_dir / "summary.json", json.dumps(summary, indent=2, default=float))


def say(args, text: str) -> None:
    """A progress line on stderr (stdout holds only ``--json``'s document), unless quiet."""
    if not getattr(args, "quiet", False):
        print(text, file=sys.stderr)


def view_html(path: Path, mech, points, values, title: str) -> None:
    try:
        from ...viz import write_cloud_html
    except ImportError:
        return
    try:
        write_cloud_html(
            path,
            mech.model,
            points,
            values,
            robot_name=mech.name,
            log_scale=True,
            label="p_f",
            title_extra=title,
            q=mech.q_reference,
        )
    except Exception as exc:  # the viewer is optional; never fail the study for it
        print(f"(view.html not written: {exc})", file=sys.stderr)


class _InOrder:
    """``run_chunks`` callback: results by chunk index, and the progress count."""

    def __init__(self, n: int, progress):
        self.results = [None] * n
        self.done = 0
        self.progress = progress

    def __call__(self, index: int, result) -> None:
        self.results[index] = result
        self.done += 1
        if self.progress is not None:
            self.progress(self.done, len(self.results))


def map_designs(fn, payloads, *, client=None, progress=None) -> list:
    """``[fn(p) for p in payloads]`` through :func:`pinclear.execution.run_chunks`, one chunk each.

    In-process when ``client`` is None, else on the ``distributed.Client``'s workers;
    the results come back in payload order whatever order the chunks finish in, so the
    study's outputs are the same either way.

    Args:
        fn: A module-level function of one payload (it runs on the workers).
        payloads: One payload per design.
        client: A ``distributed.Client``, or None.
        progress: Called with ``(designs done, designs)``, or None.
    """
    from ...execution import run_chunks

    payloads = list(payloads)
    collect = _InOrder(len(payloads), progress)
    run_chunks(fn, dict(enumerate(payloads)), collect, client=client, name="pinclear-paper")
    return collect.results
