"""Matplotlib figures of workspace maps and design sweeps, saved to files.

Every function uses the Agg backend and the one style of :mod:`pinclear.plots.style`
(caption line with robot, method, samples, e_max, cov; zeros and values below the floor
in their own labelled colours; legends off the data), writes the figure atomically
(temporary file renamed into place) and returns the path.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .style import (
    ZERO_COLOUR,
    FigureMeta,
    caption,
    legend_outside,
    pf_scale,
    pyplot,
    spans_decades,
    zero_floor_legend,
)

__all__ = ["plot_design_sweep", "plot_slice_maps"]


def _save(fig, path: str | Path) -> Path:
    from .._io import save_figure

    return save_figure(fig, path, dpi=fig.dpi, bbox_inches="tight")


def _triangulation(p: dict, ok: np.ndarray):
    """The panel's triangles split into all-positive ones and ones touching a zero."""
    from matplotlib import tri

    x, y = np.asarray(p["x"], float), np.asarray(p["y"], float)
    v = np.asarray(p["values"], float)
    if p.get("triangles") is not None:
        t = np.asarray(p["triangles"])
        t = t[np.all(ok[t], axis=1)]
    else:
        t = tri.Triangulation(x[ok], y[ok]).triangles
        t = np.flatnonzero(ok)[t]
    zero = np.any(v[t] == 0.0, axis=1)
    return tri.Triangulation(x, y, t[~zero]), (tri.Triangulation(x, y, t[zero]) if zero.any() else None)


def _panel(ax, p: dict, norm, cmap, log: bool):
    """One slice panel; returns its mappable."""
    from matplotlib.colors import ListedColormap

    v = np.asarray(p["values"], float)
    ok = np.isfinite(v)
    tr, tr_zero = _triangulation(p, ok) if log else (_triangulation(p, ok)[0], None)
    vv = np.where(ok, v, 1.0)
    mappable = ax.tripcolor(tr, vv, norm=norm, cmap=cmap, shading="gouraud")
    if tr_zero is not None:
        ax.tripcolor(tr_zero, facecolors=np.zeros(len(tr_zero.triangles)), cmap=ListedColormap([ZERO_COLOUR]))
    ax.set_aspect("equal")
    ax.set_xlabel(p.get("xlabel", "x [m]"))
    ax.set_ylabel(p.get("ylabel", "y [m]"))
    ax.set_title(p.get("title", ""), fontsize=10)
    return mappable


def plot_slice_maps(
    path: str | Path,
    panels: Sequence[dict],
    *,
    label: str = "p_f",
    log: bool = True,
    title: str = "",
    meta: FigureMeta | None = None,
    dpi: int = 110,
) -> Path:
    """Colour maps of a quantity over workspace slices, one panel each.

    Args:
        path: Output PNG.
        panels: Dictionaries with ``x``, ``y`` (coordinates [m]), ``values`` (NaN for
            points without a value), optional ``triangles`` (a ``(T, 3)`` index array,
            else a Delaunay triangulation), ``xlabel``, ``ylabel``, ``title``.
        label: Colour-bar label.
        log: Logarithmic colours: zeros are drawn in the zero colour, values below the
            floor (``1/n`` for sampling methods) in the below-floor colour, both named in
            a legend under the first panel.
        title: Figure title.
        meta: What the figure states in its caption line (robot, method, samples, e_max,
            cov); also sets the floor of a log scale.
        dpi: Resolution.
    """
    plt = pyplot()
    from matplotlib import colors

    vals_all = np.concatenate([np.asarray(p["values"], float).ravel() for p in panels])
    finite = vals_all[np.isfinite(vals_all)]
    scale = pf_scale(finite, meta) if log else None
    if log:
        norm, cmap = scale.norm(), scale.cmap()
    else:
        norm = colors.Normalize(
            vmin=finite.min() if finite.size else 0, vmax=finite.max() if finite.size else 1
        )
        cmap = "viridis"
    fig, axes = plt.subplots(1, len(panels), figsize=(5.2 * len(panels), 4.6), dpi=dpi, squeeze=False)
    mappable = None
    for ax, p in zip(axes[0], panels, strict=True):
        mappable = _panel(ax, p, norm, cmap, log)
    fig.colorbar(mappable, ax=axes[0].tolist(), label=label, shrink=0.9, extend="min" if log else "neither")
    if log:
        zero_floor_legend(axes[0][0], scale, finite)
    if title:
        fig.suptitle(title, fontsize=11)
    if meta is not None:
        caption(fig, meta)
    return _save(fig, path)


def plot_design_sweep(
    path: str | Path,
    values: Sequence[float],
    gri: Sequence[float],
    gci: Sequence[float],
    *,
    gri_std_error: Sequence[float] | None = None,
    xlabel: str = "t [m]",
    title: str = "",
    marks: Sequence[tuple[float, str]] = (),
    log_gri: bool | None = None,
    meta: FigureMeta | None = None,
    dpi: int = 110,
) -> Path:
    """GRI (left axis) and GCI (right axis) against a design parameter (paper Fig. 8).

    Args:
        path: Output PNG.
        values: Parameter values.
        gri: GRI per value.
        gci: GCI per value.
        gri_std_error: Error bars (1 standard error) on the GRI.
        xlabel: Parameter label with unit.
        title: Figure title.
        marks: Vertical reference lines ``(x, label)``.
        log_gri: Logarithmic GRI axis (default: when the GRI spans more than two decades).
        meta: What the figure states in its caption line.
        dpi: Resolution.
    """
    plt = pyplot()
    x = np.asarray(values, float)
    g = np.asarray(gri, float)
    fig, ax = plt.subplots(figsize=(6.6, 4.4), dpi=dpi)
    se = None if gri_std_error is None else np.nan_to_num(np.asarray(gri_std_error, float))
    log = bool(log_gri or (log_gri is None and spans_decades(g)))
    pos = g > 0
    if se is not None and log:  # a lower bar below zero has no place on a log axis
        se = np.vstack([np.minimum(se, 0.9 * g), se])
    ax.errorbar(
        x,
        np.where(pos | (not log), g, np.nan),
        yerr=se,
        color="tab:red",
        marker="o",
        ms=3,
        lw=1.4,
        capsize=2,
        label="GRI (left)",
    )
    ax.set_xlabel(xlabel)
    ax.set_ylabel("GRI (volume-average p_f)", color="tab:red")
    ax.tick_params(axis="y", colors="tab:red")
    if log:
        ax.set_yscale("log")
    zero = g == 0
    if zero.any():
        at = float(g[pos].min()) / 3.0 if log and pos.any() else 0.0
        where = f"drawn at {at:.1g}" if log else "on the axis"
        ax.plot(x[zero], np.full(zero.sum(), at), "v", color="k", ms=6, label=f"GRI = 0 ({where})")
    ax2 = ax.twinx()
    ax2.plot(x, gci, color="tab:blue", marker="s", ms=3, lw=1.4, label="GCI (right)")
    ax2.set_ylabel("GCI (volume-average 1/kappa)", color="tab:blue")
    ax2.tick_params(axis="y", colors="tab:blue")
    for xm, lab in marks:
        ax.axvline(xm, color="0.5", ls="--", lw=0.8, label=lab)
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    legend_outside(ax, h1 + h2, l1 + l2, where="above")
    if title:
        fig.suptitle(title, fontsize=10)
    if meta is not None:
        caption(fig, meta)
    fig.tight_layout()
    return _save(fig, path)
