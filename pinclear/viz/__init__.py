"""meshcat inspection: a robot with a workspace cloud coloured by p_f or dexterity.

Live (a meshcat server you run, or one pinclear starts and stops) or offline as a
standalone HTML page (:meth:`ViewerScene.write_html`, :func:`write_cloud_html`).
"""

from __future__ import annotations

from .browser import find_chromium, screenshot_html
from .colors import BadValuesError, ColorScale, color_scale
from .scene import (
    ViewerScene,
    cloud_values,
    dexterity_values,
    resolve_frame,
    sample_configurations,
    workspace_points,
    write_cloud_html,
)
from .server import (
    LiveWindow,
    MeshcatServer,
    RecordingWindow,
    ServerStartError,
    ViewerTimeoutError,
    running_meshcat_servers,
)
from .static import legend_html, static_page, write_text_atomic

__all__ = [
    "BadValuesError",
    "ColorScale",
    "LiveWindow",
    "MeshcatServer",
    "RecordingWindow",
    "ServerStartError",
    "ViewerScene",
    "ViewerTimeoutError",
    "cloud_values",
    "color_scale",
    "dexterity_values",
    "find_chromium",
    "legend_html",
    "resolve_frame",
    "running_meshcat_servers",
    "sample_configurations",
    "screenshot_html",
    "static_page",
    "workspace_points",
    "write_cloud_html",
    "write_text_atomic",
]
