"""Screenshots of ``pinclear view`` pages for the docs: the paper's 3R and the UR5.

Each robot gets a cloud of end-effector positions at random configurations within its
joint limits, coloured by p_f when ``pinclear.reliability.mc.pf_batch`` is available
(log scale, e_max = 1 mm, cov = 1/3) and by dexterity ``1/cond(J_t)`` otherwise. The
standalone pages are rendered by headless Chromium.

Run from the repository root::

    python examples/make_view_screenshots.py            # writes docs/view_3r.png, docs/view_ur5.png
    python examples/make_view_screenshots.py --html-dir /tmp/pages   # keep the pages too
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

from pinclear import viz
from pinclear.errors import VisualizationError
from pinclear.mechanisms.robots import load_robot

ROOT = Path(__file__).resolve().parent.parent

#: name, output file, pose to draw [rad], points, camera direction (world axes)
VIEWS = (
    ("paper_3r", "view_3r.png", np.array([0.4, -0.6, 0.9]), 400, (1.0, -1.6, 1.0)),
    ("ur5", "view_ur5.png", np.array([0.3, -1.3, 1.6, -1.0, -1.57, 0.0]), 400, (1.3, -1.6, 1.0)),
)


def values_for(model, frame, qs, *, samples: int, seed: int):
    """(values, label, log_scale, method): p_f if the reliability code exists, else dexterity."""
    try:
        v = viz.cloud_values(
            model,
            frame,
            qs,
            color_by="pf",
            e_max=1e-3,
            n_samples=samples,
            seed=seed,
            progress=sys.stderr.isatty(),
        )
        return v, "p_f", True, f"Monte Carlo, {samples} samples/pose"
    except VisualizationError as exc:
        print(f"p_f not available ({exc}); colouring by dexterity", file=sys.stderr)
        return viz.dexterity_values(model, frame, qs), "dexterity 1/cond(J_t)", False, "dexterity"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out-dir", type=Path, default=ROOT / "docs")
    parser.add_argument("--html-dir", type=Path, default=None, help="also keep the pages here")
    parser.add_argument("--samples", type=int, default=20000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--size", type=int, nargs=2, default=(640, 480), metavar=("W", "H"))
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        html_dir = args.html_dir or Path(tmp)
        html_dir.mkdir(parents=True, exist_ok=True)
        for name, png, q, n, direction in VIEWS:
            robot = load_robot(name)
            frame = robot.default_frame
            qs = viz.sample_configurations(robot.model, n, seed=args.seed)
            pts = viz.workspace_points(robot.model, frame, qs)
            values, label, log_scale, method = values_for(
                robot.model, frame, qs, samples=args.samples, seed=args.seed
            )
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)
                visual = robot.visual_model()
            with viz.ViewerScene(robot.model, visual, frame=frame, robot_name=name) as scene:
                scene.show_pose(q)
                scale = scene.add_cloud(pts, values, log_scale=log_scale, label=label)
                scene.frame_all(direction=direction, margin=1.25)
                lines = scene.legend_lines(
                    e_max=1e-3 if log_scale else None,
                    cov=1 / 3 if log_scale else None,
                    method=method,
                    extra=f"frame {frame}, {n} poses",
                )
                page = scene.write_html(html_dir / f"{Path(png).stem}.html", lines=lines)
            out = viz.screenshot_html(page, args.out_dir / png, size=tuple(args.size))
            print(f"{out}: {name}, {scale.describe()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
