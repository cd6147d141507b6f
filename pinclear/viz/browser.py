"""Screenshots of standalone pages with headless Chromium (tests, docs figures).

Chromium is found as ``chromium`` on PATH or ``/usr/bin/chromium`` (Debian package
``chromium``). It runs headless with networking, sync and updates off, a throw-away
profile, software WebGL (SwiftShader), and is always ended, with every helper process
it forked, when the screenshot is written or the timeout passes.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import tempfile
from pathlib import Path

from ..errors import VisualizationError

__all__ = ["find_chromium", "screenshot_html"]


def find_chromium() -> str | None:
    """Path of a Chromium executable, or None."""
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    return "/usr/bin/chromium" if os.access("/usr/bin/chromium", os.X_OK) else None


def screenshot_html(
    page: str | os.PathLike,
    png: str | os.PathLike,
    *,
    size: tuple[int, int] = (800, 600),
    timeout: float = 45.0,
    budget_ms: int = 5000,
    chromium: str | None = None,
) -> Path:
    """Render a local HTML page and save a PNG screenshot.

    Args:
        page: The ``.html`` file.
        png: Output PNG file.
        size: Window width and height in [px].
        timeout: Longest run of the browser in [s]; it is killed after that.
        budget_ms: Virtual time the page gets before the screenshot, in [ms].
        chromium: Browser executable (default: :func:`find_chromium`).

    Returns:
        The PNG path.

    Raises:
        VisualizationError: no Chromium, or it wrote no screenshot in time.
    """
    exe = chromium or find_chromium()
    if exe is None:
        raise VisualizationError(
            "no chromium executable found (looked for chromium, chromium-browser, "
            "/usr/bin/chromium); install it, e.g. `apt-get install -y chromium`"
        )
    page, png = Path(page).resolve(), Path(png).resolve()
    if not page.is_file():
        raise VisualizationError(f'page "{page}" does not exist')
    if png.exists():
        png.unlink()
    with tempfile.TemporaryDirectory(prefix="pinclear-chromium-") as profile:
        cmd = [
            exe,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--no-first-run",
            "--disable-quic",
            "--disable-extensions",
            f"--user-data-dir={profile}",
            "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader",
            "--run-all-compositor-stages-before-draw",
            f"--virtual-time-budget={int(budget_ms)}",
            f"--window-size={int(size[0])},{int(size[1])}",
            f"--screenshot={png}",
            page.as_uri(),
        ]
        proc = subprocess.Popen(
            cmd,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        try:
            out, _ = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            out = f"(killed after {timeout:g} s)".encode()
        finally:
            # chromium forks helpers into the session it leads: end that whole group
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
            proc.wait(timeout=10)
    if not png.is_file():
        tail = out.decode("utf-8", "replace")[-1500:] if out else ""
        raise VisualizationError(f'chromium wrote no screenshot of "{page}"; its output: {tail}')
    return png
