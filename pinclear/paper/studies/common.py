"""Helpers shared by the parallel-mechanism studies (5R, CPM): p_f over poses, GRI, files."""

from __future__ import annotations

import csv
import math
import warnings
from pathlib import Path

import numpy as np

from ..._io import atomic_path, save_figure
from ...clearance import ClearanceSpec
from ...mechanisms.closed.propagation import closed_limit_state
from ...reliability.mc import monte_carlo, monte_carlo_batch


def pf_over(mech, qs, *, rule, samples, seed, method=None, clearance=None, e_max=1e-3):
    """``(p_f, se)`` arrays over assembled configurations ``qs`` (list)."""
    clearance = clearance or ClearanceSpec()
    data = mech.data()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        lss = [closed_limit_state(mech, data, q, clearance, rule=rule, e_max=e_max) for q in qs]
    if not lss:
        return np.zeros(0), np.zeros(0)
    if rule == "closure" and method in (None, "mc"):
        res = monte_carlo_batch(lss, n_samples=samples, seed=seed)
    elif method in (None, "mc"):
        res = [monte_carlo(ls, n_samples=samples, seed=seed) for ls in lss]
    else:
        from ...reliability import estimate

        res = [estimate(ls, method) for ls in lss]
    pf = np.array([r.p_f for r in res])
    se = np.array([r.std_error if r.std_error is not None else math.nan for r in res])
    return pf, se


def gri_of(pf, se):
    """Volume average (equal task-space weights) and a conservative standard error.

    With common random numbers the per-point estimates are positively correlated, so
    the mean of the standard errors (perfect correlation) bounds the GRI's error.
    """
    if len(pf) == 0:
        return math.nan, math.nan
    return float(np.mean(pf)), float(np.mean(se))


def write_csv(path: Path, header, rows) -> None:
    with atomic_path(path) as tmp, tmp.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for r in rows:
            w.writerow([f"{v:.6g}" if isinstance(v, float) else v for v in r])


def save_fig(fig, path: Path) -> None:
    save_figure(fig, path, dpi=110, bbox_inches="tight")


def study_options(args, *, quick_samples: int = 4000, samples: int = 20000):
    """``(quick, samples, seed, method)`` of a ``pinclear paper`` invocation."""
    quick = bool(getattr(args, "quick", False))
    n = getattr(args, "samples", None) or (quick_samples if quick else samples)
    return quick, n, getattr(args, "seed", 0) or 0, getattr(args, "method", None)


def say(args, text: str) -> None:
    if not getattr(args, "quiet", False):
        print(text)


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
        print(f"(view.html not written: {exc})")
