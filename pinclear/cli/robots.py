"""``pinclear robots``: every robot name pinclear accepts, with its joints and default frame."""

from __future__ import annotations

import argparse

from .common import print_json

__all__ = ["add_parser", "robot_rows", "run"]


def add_parser(sub) -> None:
    p = sub.add_parser(
        "robots",
        help="list the robot names pinclear accepts (example-robot-data and generated)",
        description="List every robot name the other commands take as URDF_OR_NAME: the "
        "models pinclear generates (paper_3r, paper_5r, paper_cpm) and every URDF shipped by "
        "example-robot-data, wherever it lives in the package. For each: the number of "
        "1-DoF joints, the default end-effector frame (used when --frame is not given) and "
        "the file.",
    )
    p.add_argument("--json", action="store_true", help="print one JSON list of objects")
    p.add_argument(
        "--names-only", action="store_true", help="names only, one per line (no model is loaded)"
    )
    p.set_defaults(run=run)


def robot_rows(names: list[str] | None = None) -> list[dict]:
    """One row per robot name: ``name``, ``joints``, ``default_frame``, ``path``, ``error``."""
    from ..errors import PinclearError
    from ..mechanisms.robots import GENERATED_CLOSED, known_robot_names, load_robot, resolve_urdf

    rows = []
    for name in names or [*known_robot_names(), *sorted(GENERATED_CLOSED)]:
        row = {"name": name, "joints": None, "default_frame": None, "path": None, "error": None}
        if name in GENERATED_CLOSED:
            row.update(path="(generated closed chain)", default_frame="(sidecar)")
            rows.append(row)
            continue
        try:
            robot = load_robot(name)
            row["path"] = str(robot.urdf_path) if robot.urdf_path else "(generated)"
            row["joints"] = int(sum(1 for j in robot.model.joints[1:] if j.nv == 1))
            row["default_frame"] = robot.default_frame
        except PinclearError as exc:
            row["error"] = str(exc)
            try:
                row["path"] = str(resolve_urdf(name)[1])
            except PinclearError:
                pass
        rows.append(row)
    return rows


def run(args: argparse.Namespace) -> int:
    from ..mechanisms.robots import GENERATED_CLOSED, known_robot_names

    if args.names_only:
        for name in [*known_robot_names(), *sorted(GENERATED_CLOSED)]:
            print(name)
        return 0
    rows = robot_rows()
    if args.json:
        print_json(rows)
        return 0
    width = max(len(r["name"]) for r in rows)
    fwidth = max(len(str(r["default_frame"] or "-")) for r in rows)
    print(f"{'name':<{width}}  {'joints':>6}  {'default frame':<{fwidth}}  path")
    for r in rows:
        joints = "-" if r["joints"] is None else str(r["joints"])
        frame = r["default_frame"] or "-"
        where = r["path"] or ""
        if r["error"]:
            where += f"  (cannot load: {r['error'][:80]})"
        print(f"{r['name']:<{width}}  {joints:>6}  {frame:<{fwidth}}  {where}")
    return 0
