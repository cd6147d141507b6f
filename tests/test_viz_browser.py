"""The standalone page renders in a real browser, and its cloud shows the right colours.

Headless Chromium (``/usr/bin/chromium``; `.ci/run` installs the Debian package
``chromium``) opens the page from disk with networking disabled, software WebGL
(SwiftShader), and writes a screenshot. The pixels must show viridis' dark purple
where the values are zero (clipped to the log floor), its teal where they sit
mid-scale and its yellow where they are highest: colours read back from the GPU
pipeline, not from our own code.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from pinclear.viz.browser import find_chromium

CHROMIUM = find_chromium()

pytestmark = pytest.mark.skipif(
    CHROMIUM is None, reason="chromium not installed (apt-get install -y chromium)"
)

#: Viridis end and middle colours (matplotlib's published table, sRGB).
PURPLE = np.array([0x44, 0x01, 0x54]) / 255.0  # viridis(0.0)
TEAL = np.array([0x21, 0x91, 0x8C]) / 255.0  # viridis(0.5)
YELLOW = np.array([0xFD, 0xE7, 0x25]) / 255.0  # viridis(1.0)


def screenshot(page: Path, png: Path, *, timeout: float = 45.0) -> np.ndarray:
    """Render ``page`` in headless Chromium and return the screenshot as (H, W, 3)."""
    import matplotlib.image

    from pinclear.viz.browser import screenshot_html

    screenshot_html(page, png, size=(800, 600), timeout=timeout)
    img = matplotlib.image.imread(str(png))
    return np.asarray(img[..., :3], dtype=float)


def _leftover_browsers() -> list[int]:
    """Pids of live processes running with one of our throw-away chromium profiles."""
    pids = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/cmdline", "rb") as f:
                cmd = f.read()
            with open(f"/proc/{entry}/stat") as f:
                state = f.read().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if b"pinclear-chromium-" in cmd and state != "Z":
            pids.append(int(entry))
    return pids


@pytest.fixture(autouse=True)
def no_browser_left():
    yield
    assert _leftover_browsers() == [], "chromium processes survived the screenshot"


def _mask(img: np.ndarray, color: np.ndarray, tol: float = 0.12) -> np.ndarray:
    return np.linalg.norm(img - color, axis=-1) < tol


def test_static_page_cloud_colours_match_values(tmp_path):
    from pinclear.mechanisms.robots import load_robot
    from pinclear.viz import ViewerScene

    robot = load_robot("paper_3r")
    rng = np.random.default_rng(3)
    # three blocks of points left / middle / right, seen from -y
    xs = np.array([-0.45, 0.0, 0.45])
    vals = np.array([0.0, 10**-3.5, 1e-1])  # floor 1e-6: positions 0, 0.5, 1 on the log scale
    pts, values = [], []
    for x, v in zip(xs, vals, strict=True):
        p = np.column_stack(
            [
                x + rng.uniform(-0.08, 0.08, 60),
                rng.uniform(-0.05, 0.05, 60),
                rng.uniform(0.25, 0.45, 60),
            ]
        )
        pts.append(p)
        values.append(np.full(60, v))
    pts, values = np.vstack(pts), np.concatenate(values)
    with ViewerScene(robot.model, None, frame="ee", robot_name="paper_3r") as scene:
        scale = scene.add_cloud(pts, values, log_scale=True, floor=1e-6, point_size=0.03)
        scene.set_camera([0.0, 0.0, 0.25], [0.0, -1.5, 0.35])
        lines = scene.legend_lines(e_max=1e-3, cov=1 / 3, method="fake values")
        page = scene.write_html(tmp_path / "page.html", lines=lines)
    assert scale.n_clipped == 60
    text = page.read_text()
    assert "<title>pinclear: paper_3r | e_max = 0.001 m, cov = 0.3333, method: fake values</title>" in text
    assert "(incl. 0) drawn at the floor" in text

    img = screenshot(page, tmp_path / "shot.png")
    h, w, _ = img.shape
    assert (h, w) == (600, 800)
    body = img.copy()
    body[:140] = 1.0  # the legend overlay (itself a viridis bar) and the controls bar
    cols = np.arange(w)[None, :].repeat(h, axis=0)
    found = {}
    for name, color in (("purple", PURPLE), ("teal", TEAL), ("yellow", YELLOW)):
        m = _mask(body, color)
        assert m.sum() > 200, f"only {m.sum()} {name} pixels: the cloud is not drawn as expected"
        found[name] = cols[m].mean() / w
    # zero values (clipped to the floor) on the left, mid-scale in the middle, high on the right
    assert found["purple"] < 0.4 < found["teal"] < 0.6 < found["yellow"], found
    # the legend overlay itself is drawn: its bar runs purple -> yellow left to right
    legend = img[:140, :400]
    lp, ly = _mask(legend, PURPLE), _mask(legend, YELLOW)
    assert lp.any() and ly.any()
    assert cols[:140, :400][lp].mean() < cols[:140, :400][ly].mean()


def test_ur5_meshes_render(tmp_path):
    """The UR5's example-robot-data meshes load (package:// resolved) and are drawn."""
    from pinclear.mechanisms.robots import load_robot
    from pinclear.viz import ViewerScene

    robot = load_robot("ur5")
    with ViewerScene(robot.model, robot.visual_model(), frame="tool0", robot_name="ur5") as scene:
        scene.show_pose(np.array([0.0, -1.2, 1.5, -0.3, 1.2, 0.0]))
        scene.set_camera([0.2, 0.0, 0.4], [1.0, -1.4, 1.0])
        page = scene.write_html(tmp_path / "ur5.html")
    img = screenshot(page, tmp_path / "ur5.png")
    body = img[140:]
    # the UR5 meshes have blue joint caps and black rings; the grey fallback cylinders,
    # the red end-effector marker and the light background have neither
    blue = (body[..., 2] - body[..., 0] > 0.12) & (body.mean(axis=-1) < 0.6)
    black = body.max(axis=-1) < 0.2
    assert blue.sum() > 300, f"only {blue.sum()} blue pixels: the UR5 meshes are not drawn"
    assert black.sum() > 100, f"only {black.sum()} black pixels: the UR5 meshes are not drawn"
