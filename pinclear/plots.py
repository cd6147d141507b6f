"""Matplotlib figures of workspace maps and design sweeps, saved to files.

Every function uses the Agg backend, writes the figure atomically (temporary file
renamed into place) and returns the path.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

__all__ = ["plot_design_sweep", "plot_slice_maps"]


def _save(fig, path: str | Path) -> Path:
    from ._io import save_figure

    return save_figure(fig, path, dpi=fig.dpi)


def plot_slice_maps(
    path: str | Path,
    panels: Sequence[dict],
    *,
    label: str = "p_f",
    log: bool = True,
    title: str = "",
    floor: float | None = None,
    dpi: int = 110,
) -> Path:
    """Colour maps of a quantity over workspace slices, one panel each.

    Args:
        path: Output PNG.
        panels: Dictionaries with ``x``, ``y`` (coordinates [m]), ``values`` (NaN for
            points without a value), optional ``triangles`` (a ``(T, 3)`` index array,
            else a Delaunay triangulation), ``xlabel``, ``ylabel``, ``title``.
        label: Colour-bar label.
        log: Logarithmic colours (zeros are drawn at ``floor``).
        title: Figure title.
        floor: Smallest value shown on a log scale (default: half the smallest
            positive value).
        dpi: Resolution.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import colors, tri

    vals_all = np.concatenate([np.asarray(p["values"], float).ravel() for p in panels])
    finite = vals_all[np.isfinite(vals_all)]
    if log:
        pos = finite[finite > 0]
        lo = floor if floor is not None else (pos.min() / 2 if pos.size else 1e-6)
        hi = max(finite.max() if finite.size else 1.0, lo * 10)
        norm = colors.LogNorm(vmin=lo, vmax=hi)
    else:
        norm = colors.Normalize(
            vmin=finite.min() if finite.size else 0.0, vmax=finite.max() if finite.size else 1.0
        )
    fig, axes = plt.subplots(1, len(panels), figsize=(5.2 * len(panels), 4.4), dpi=dpi, squeeze=False)
    mappable = None
    for ax, p in zip(axes[0], panels, strict=True):
        x, y = np.asarray(p["x"], float), np.asarray(p["y"], float)
        v = np.asarray(p["values"], float).copy()
        if log:
            v = np.where(np.isfinite(v), np.maximum(v, norm.vmin), np.nan)
        ok = np.isfinite(v)
        if p.get("triangles") is not None:
            t = np.asarray(p["triangles"])
            t = t[np.all(ok[t], axis=1)]
            tr = tri.Triangulation(x, y, t)
            vv = np.where(ok, v, norm.vmin if log else 0.0)
        else:
            tr = tri.Triangulation(x[ok], y[ok])
            vv = v[ok]
        mappable = ax.tripcolor(tr, vv, norm=norm, shading="gouraud", cmap="viridis")
        ax.set_aspect("equal")
        ax.set_xlabel(p.get("xlabel", "x [m]"))
        ax.set_ylabel(p.get("ylabel", "y [m]"))
        ax.set_title(p.get("title", ""), fontsize=10)
    fig.colorbar(mappable, ax=axes[0].tolist(), label=label, shrink=0.9)
    if title:
        fig.suptitle(title, fontsize=11)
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
    log_gri: bool = False,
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
        log_gri: Logarithmic GRI axis.
        dpi: Resolution.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = np.asarray(values, float)
    fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=dpi)
    se = None if gri_std_error is None else np.nan_to_num(np.asarray(gri_std_error, float))
    ax.errorbar(x, gri, yerr=se, color="tab:red", marker="o", ms=3, lw=1.4, capsize=2, label="GRI")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("GRI (volume-average p_f)", color="tab:red")
    ax.tick_params(axis="y", colors="tab:red")
    if log_gri:
        ax.set_yscale("symlog", linthresh=1e-5)
    ax2 = ax.twinx()
    ax2.plot(x, gci, color="tab:blue", marker="s", ms=3, lw=1.4, label="GCI")
    ax2.set_ylabel("GCI (volume-average 1/kappa)", color="tab:blue")
    ax2.tick_params(axis="y", colors="tab:blue")
    for xm, lab in marks:
        ax.axvline(xm, color="0.5", ls="--", lw=0.8)
        ax.text(xm, ax.get_ylim()[0], " " + lab, va="bottom", ha="left", fontsize=8, color="0.3")
    lines = ax.get_legend_handles_labels()[0] + ax2.get_legend_handles_labels()[0]
    ax.legend(lines, ["GRI", "GCI"], loc="upper center", fontsize=9)
    if title:
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return _save(fig, path)
