"""Standalone meshcat pages: viewer javascript, recorded commands, legend overlay.

meshcat 0.3.2 builds its static page on the *server* (``get_scene``). This module
builds the same page offline: the bundled ``viewer/dist/main.min.js`` inlined, then
every recorded command as base64 msgpack handed to ``viewer.handle_command_bytearray``
in order, then an HTML overlay with the title and colour legend. The page needs no
server and no network.
"""

from __future__ import annotations

import base64
import html
import os
from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..errors import OutputError, VisualizationError
from .colors import ColorScale, format_value

__all__ = [
    "legend_html",
    "live_page",
    "static_page",
    "title_lines",
    "viewer_js",
    "write_text_atomic",
]


@lru_cache(maxsize=1)
def viewer_js() -> str:
    """The meshcat viewer bundle (``main.min.js``) shipped with the meshcat package."""
    import meshcat

    path = Path(meshcat.viewer_assets_path()) / "dist" / "main.min.js"
    try:
        return path.read_text(encoding="utf-8")
    except OSError as exc:
        raise VisualizationError(
            f"meshcat's viewer bundle {path} cannot be read ({exc}); reinstall it with "
            "`pip install --force-reinstall meshcat`"
        ) from exc


def title_lines(robot_name: str, *, e_max=None, cov=None, method=None, extra: str = "") -> list[str]:
    """Legend title lines stating robot, e_max [m], cov and method (those given)."""
    head = f"pinclear: {robot_name}"
    if extra:
        head += f" - {extra}"
    lines = [head]
    facts = []
    if e_max is not None:
        facts.append(f"e_max = {e_max:g} m")
    if cov is not None:
        facts.append(f"cov = {cov:.4g}")
    if method:
        facts.append(f"method: {method}")
    if facts:
        lines.append(", ".join(facts))
    return lines


def legend_html(
    scale: ColorScale | None,
    lines: list[str],
    *,
    threshold: float | None = None,
    layers: dict[str, bool] | None = None,
    notes: Sequence[str] = (),
) -> str:
    """The legend, in a column on the left of the page: text, colour bar, zero, layers.

    The viewer's canvas starts right of the column (see :func:`static_page`), so the
    legend never covers the robot or the cloud, at any window size.

    Args:
        scale: The colour scale of the cloud, or None for text only.
        lines: Lines of text above the bar (robot, e_max, cov, method, ...); the first
            is bold.
        threshold: p_f of the iso-surface, marked on the bar with a magenta tick.
        layers: Layer names and whether they show at load (listed as a hint to the
            controls panel).
        notes: Extra small lines under the bar.
    """
    parts = ['<div id="pinclear-legend">']
    for k, line in enumerate(lines):
        cls = "pl-line pl-head" if k == 0 else "pl-line"
        parts.append(f'<div class="{cls}">{html.escape(line)}</div>')
    if scale is not None:
        stops = ", ".join(
            f"rgb({int(round(255 * r))},{int(round(255 * g))},{int(round(255 * b))}) {100 * i / 63:.1f}%"
            for i, (r, g, b) in enumerate(scale.ramp(64))
        )
        parts.append('<div class="pl-barbox">')
        parts.append(f'<div class="pl-bar" style="background: linear-gradient(to right, {stops});"></div>')
        if threshold is not None and threshold > 0:
            t = float(scale.normalize(np.array([threshold]))[0])
            parts.append(f'<div class="pl-thr" style="left: {100 * t:.1f}%"></div>')
        parts.append("</div>")
        parts.append('<div class="pl-ticks">')
        for t, v in scale.ticks(3 if scale.vmax > scale.vmin else 1):
            parts.append(f'<span style="left: {100 * t:.1f}%">{html.escape(_tick(v))}</span>')
        parts.append("</div>")
        parts.append(f'<div class="pl-small">{html.escape(scale.describe())}</div>')
        if scale.log and scale.zero_color is not None:
            r, g, b = (int(round(255 * c)) for c in scale.zero_color)
            parts.append(
                f'<div class="pl-small"><span class="pl-key" style="background: rgb({r},{g},{b}); '
                f'opacity: 1"></span>{html.escape(scale.label)} = 0 ({scale.n_zero} points)</div>'
            )
    if threshold is not None:
        shown = [on for k, on in (layers or {}).items() if k.endswith("isosurface")]
        hidden = " (hidden)" if shown and not any(shown) else ""
        parts.append(
            f'<div class="pl-small"><span class="pl-key"></span>iso-surface: '
            f"p_f = {html.escape(format_value(threshold))}{hidden}</div>"
        )
    for note in notes:
        parts.append(f'<div class="pl-small">{html.escape(note)}</div>')
    if layers:
        names = ", ".join(name + ("" if on else " (hidden)") for name, on in layers.items())
        parts.append(
            f'<div class="pl-small pl-hint">layers (Open Controls &rarr; Scene &rarr; pinclear): '
            f"{html.escape(names)}</div>"
        )
    parts.append("</div>")
    return "\n".join(parts)


#: Width of the legend column [px], on wide and on narrow (<= 900 px) windows.
LEGEND_WIDTH = (250, 190)


def _tick(x: float) -> str:
    """A short tick label: ``0.35``, ``1.7e-3``."""
    if x == 0.0 or 1e-2 <= abs(x) < 1e4:
        return f"{x:.3g}"
    mant, exp = f"{x:.1e}".split("e")
    return f"{mant.rstrip('0').rstrip('.')}e{int(exp)}"


_STYLE = (
    """
html, body { margin: 0; height: 100%; overflow: hidden; }
body { --plw: 0px; }
body.pl-with-legend { --plw: WIDEpx; }
@media (max-width: 900px) { body.pl-with-legend { --plw: NARROWpx; } }
#meshcat-pane, #pinclear-live { position: absolute; top: 0; bottom: 0; left: var(--plw); right: 0;
  width: calc(100vw - var(--plw)); height: 100vh; overflow: hidden; border: 0; }
#pinclear-legend { position: absolute; left: 0; top: 0; bottom: 0; width: var(--plw);
  box-sizing: border-box; overflow-y: auto; overflow-x: hidden; background: #fff; color: #111;
  border-right: 1px solid #ccc; font: 11px/1.3 sans-serif; padding: 6px 12px; z-index: 10; }
@media (max-width: 900px) { #pinclear-legend { font-size: 10px; padding: 4px 10px; } }""".replace(
        "WIDE", str(LEGEND_WIDTH[0])
    ).replace("NARROW", str(LEGEND_WIDTH[1]))
    + """
#pinclear-legend .pl-head { font-weight: bold; }
#pinclear-legend .pl-barbox { position: relative; height: 10px; margin: 4px 10px 0; }
#pinclear-legend .pl-bar { height: 10px; width: 100%; }
#pinclear-legend .pl-thr { position: absolute; top: -3px; width: 3px; height: 16px;
  margin-left: -1px; background: #E0307A; }
#pinclear-legend .pl-ticks { position: relative; height: 13px; margin: 0 10px; font-size: 10px; }
#pinclear-legend .pl-ticks span { position: absolute; transform: translateX(-50%);
  white-space: nowrap; }
#pinclear-legend .pl-small { font-size: 10px; margin-top: 2px; }
#pinclear-legend .pl-hint { color: #555; }
#pinclear-legend .pl-key { display: inline-block; width: 10px; height: 10px; margin-right: 4px;
  vertical-align: -1px; background: #E0307A; opacity: 0.75; }
"""
)


def _head(title: str) -> str:
    """The pages' shared start: doctype, ``<head>`` with the escaped title and the style."""
    return f"""<!DOCTYPE html>
<html>
<head>
<meta charset="utf-8">
<title>{html.escape(title)}</title>
<style>{_STYLE}</style>
</head>
"""


def static_page(commands: list[bytes], *, title: str, overlay: str = "") -> str:
    """A complete standalone HTML page replaying ``commands`` in a meshcat viewer.

    Args:
        commands: msgpack-packed meshcat commands, in drawing order.
        title: Page title (escaped here).
        overlay: Raw HTML placed over the viewer (e.g. :func:`legend_html`).
    """
    blobs = ",\n".join('"' + base64.b64encode(c).decode("ascii") + '"' for c in commands)
    return f"""{_head(title)}<body>
<div id="meshcat-pane"></div>
{overlay}
<script>
if (document.getElementById("pinclear-legend")) {{ document.body.className = "pl-with-legend"; }}
</script>
<script>
{viewer_js()}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
var pinclearCommands = [
{blobs}
];
for (var i = 0; i < pinclearCommands.length; i++) {{
  var s = atob(pinclearCommands[i]);
  var bytes = new Uint8Array(s.length);
  for (var k = 0; k < s.length; k++) {{ bytes[k] = s.charCodeAt(k); }}
  viewer.handle_command_bytearray(bytes);
}}
document.title = {_js_string(title)};
</script>
</body>
</html>
"""


def live_page(web_url: str, *, title: str, overlay: str = "") -> str:
    """A page showing the live meshcat viewer at ``web_url`` (in a frame) beside the
    same legend as the standalone page: meshcat's own page has no place for one."""
    body_class = "pl-with-legend" if overlay else ""
    return f"""{_head(title)}<body class="{body_class}">
<iframe id="pinclear-live" src="{html.escape(web_url, quote=True)}"></iframe>
{overlay}
</body>
</html>
"""


def _js_string(text: str) -> str:
    import json

    return json.dumps(text).replace("</", "<\\/")


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file renamed into place.

    A reader never sees a half-written file; on any error the temporary file is
    removed and the old file (if any) is left untouched.

    Raises:
        VisualizationError: the directory does not exist or is not writable.
    """
    from .._io import write_text_atomic as _write

    try:
        return _write(path, text)
    except OutputError as exc:
        raise VisualizationError(str(exc)) from None
