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
    body[h - 150 :, :420] = 1.0  # the legend overlay (bottom left; itself a viridis bar)
    body[:24] = 1.0  # the controls button
    cols = np.arange(w)[None, :].repeat(h, axis=0)
    found = {}
    for name, color in (("purple", PURPLE), ("teal", TEAL), ("yellow", YELLOW)):
        m = _mask(body, color)
        assert m.sum() > 200, f"only {m.sum()} {name} pixels: the cloud is not drawn as expected"
        found[name] = cols[m].mean() / w
    # zero values (clipped to the floor) on the left, mid-scale in the middle, high on the right
    assert found["purple"] < 0.4 < found["teal"] < 0.6 < found["yellow"], found
    # the legend overlay itself is drawn: its bar runs purple -> yellow left to right
    legend = img[h - 150 :, :420]
    lp, ly = _mask(legend, PURPLE), _mask(legend, YELLOW)
    assert lp.any() and ly.any()
    assert cols[h - 150 :, :420][lp].mean() < cols[h - 150 :, :420][ly].mean()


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
    body = img[24 : img.shape[0] - 150]
    # the UR5 meshes have blue joint caps and black rings; the grey fallback cylinders,
    # the red end-effector marker and the light background have neither
    blue = (body[..., 2] - body[..., 0] > 0.12) & (body.mean(axis=-1) < 0.6)
    black = body.max(axis=-1) < 0.2
    assert blue.sum() > 300, f"only {blue.sum()} blue pixels: the UR5 meshes are not drawn"
    assert black.sum() > 100, f"only {black.sum()} black pixels: the UR5 meshes are not drawn"


# ---------------------------------------------------------------- layers
#: The iso-surface is magenta (layers.SURFACE_COLOR 0xE0307A), the worst pose orange (0xF28C28).


def _pink(img: np.ndarray) -> np.ndarray:
    """Pixels tinted by the translucent magenta surface over the light background."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return (r - g > 0.12) & (b - g > 0.04) & (r > b)


def _sphere_field():
    """log10 p_f = -1 - 3 r / 0.2 around (-0.3, 0, 0.3): p_f = 1e-2.5 on the sphere r = 0.1 m."""
    from pinclear.viz.fields import TaskField

    axes = (np.linspace(-0.6, 0.6, 49), np.linspace(-0.3, 0.3, 25), np.linspace(0.0, 0.6, 25))
    x, y, z = np.meshgrid(*axes, indexing="ij")
    r = np.sqrt((x + 0.3) ** 2 + y**2 + (z - 0.3) ** 2)
    return TaskField(axes, (0, 1, 2), -1.0 - 3.0 * r / 0.2)


def _layer_scene(layer: str):
    """A 3R scene seen from -y with one layer drawn (robot hidden), and what it shows."""
    from pinclear.mechanisms.robots import load_robot
    from pinclear.viz import ViewerScene, color_scale
    from pinclear.viz.fields import TaskField

    robot = load_robot("paper_3r")
    scene = ViewerScene(robot.model, None, frame="ee", robot_name="paper_3r")
    fld = _sphere_field()
    scale = color_scale(np.array([1e-4, 1e-1]), log=True, label="p_f")
    scene.scale = scale
    if layer == "isosurface":
        assert scene.add_isosurface(fld, 10**-2.5) > 0
    elif layer == "slice":
        x = np.meshgrid(*fld.axes, indexing="ij")[0]
        linear = TaskField(fld.axes, (0, 1, 2), -2.5 + 2.5 * x / 0.6)  # 1e-5 left .. 1 right
        scene.add_slice(linear, axis=1, value=0.0, scale=scale)
    elif layer == "worst_pose":
        scene.add_worst_pose(np.array([0.0, -0.3, 0.5]))
    scene.set_visible("robot", False)
    scene.set_camera([0.0, 0.0, 0.3], [0.0, -1.2, 0.3])
    return scene


@pytest.mark.parametrize("layer", ["isosurface", "slice", "worst_pose", "none"])
def test_each_layer_draws_where_it_must_and_nowhere_else(layer, tmp_path):
    scene = _layer_scene(layer)
    with scene:
        page = scene.write_html(tmp_path / "p.html", lines=["layer test"])
    img = screenshot(page, tmp_path / "p.png")
    h, w, _ = img.shape
    body = img.copy()
    body[h - 150 :, :420] = 1.0  # the legend (bottom left)
    body[:24] = 1.0  # meshcat's controls button
    cols, rows = np.meshgrid(np.arange(w), np.arange(h))
    pink = _pink(body)
    purple, yellow = _mask(body, PURPLE, 0.15), _mask(body, YELLOW, 0.15)
    # the lit orange skeleton: red high, green middle, blue low (viridis never is)
    orange = (body[..., 0] > 0.6) & (body[..., 1] > 0.25) & (body[..., 1] < 0.7) & (body[..., 2] < 0.35)
    if layer == "isosurface":
        # the sphere r = 0.1 m about x = -0.3 m: left of centre, nothing on the right half
        assert pink.sum() > 500, pink.sum()
        assert pink[:, w // 2 :].sum() == 0
        cx = cols[pink].mean() / w
        assert 0.15 < cx < 0.45, cx
    else:
        assert pink.sum() < 20, f"{pink.sum()} magenta pixels without an iso-surface"
    if layer == "slice":
        # log10 p_f rises with x, from below the floor (purple, left) to above the top
        # of the scale (yellow, right): both ends of viridis, in that order
        assert yellow.sum() > 200 and purple.sum() > 200, (yellow.sum(), purple.sum())
        assert cols[purple].mean() < 0.5 * w < cols[yellow].mean()
    else:
        assert yellow.sum() < 20 and purple.sum() < 20
    if layer == "worst_pose":
        assert orange.sum() > 100, orange.sum()
        assert rows[orange].mean() < 0.8 * h  # the arm above the bottom edge
    else:
        assert orange.sum() < 20


def test_closed_chain_page_shows_robot_and_cloud(tmp_path):
    """`pinclear view paper_5r`: the skeleton (grey links) and the p_f cloud render."""
    from pinclear.cli import main

    out = tmp_path / "5r.html"
    assert main(["view", "paper_5r", "--samples", "2000", "--grid", "25", "--html", str(out), "--quiet"]) == 0
    img = screenshot(out, tmp_path / "5r.png")
    body = img.copy()
    h = img.shape[0]
    body[h - 170 :, :420] = 1.0
    body[:24] = 1.0
    grey = np.linalg.norm(body - np.array([0x8C, 0x96, 0xA0]) / 255.0, axis=-1) < 0.12
    viridis = _mask(body, PURPLE, 0.15) | _mask(body, YELLOW, 0.2) | _mask(body, TEAL, 0.15)
    assert grey.sum() > 300, f"only {grey.sum()} grey link pixels"
    assert viridis.sum() > 300, f"only {viridis.sum()} cloud pixels"
