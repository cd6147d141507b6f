"""The timed pilot and ``--yes`` on every command that takes a sample
count over many poses, the view's clouds and CSV point sets sized against the memory
budget, and ``--help`` of every example script.

Pilot timings are faked (``duration.time_pilot`` is replaced): the fake still runs the
real pilot computation at a tiny size, so a broken pilot fails here, but no test depends
on how fast the machine is.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pinclear._budget import MemoryBudgetError, use_budget
from pinclear.cli import main
from pinclear.errors import BadRegionError, InvalidParameterError
from pinclear.execution import estimates as duration
from pinclear.workspace import PointSet

ROOT = Path(__file__).resolve().parents[1]
TRAJECTORY = ROOT / "examples" / "task_ur5.csv"


def fake_timing(monkeypatch, per_pose_sample: float, per_pose: float = 0.0) -> list:
    """Replace the pilot's clock: ``t(p, s) = p * (per_pose + per_pose_sample * s)``.

    The real pilot still runs at 2 poses x 16 samples; returns the (p, s) asked for."""
    calls = []

    def timed(pilot, p, s):
        calls.append((p, s))
        pilot(min(p, 2), 16)
        return p * (per_pose + per_pose_sample * s)

    monkeypatch.setattr(duration, "time_pilot", timed)
    return calls


def one_line(capsys, argv, *needles, status=2, where: Path | None = None) -> str:
    before = sorted(where.rglob("*")) if where is not None else None
    got = main(argv)
    err = capsys.readouterr().err
    assert got == status, err
    assert "Traceback" not in err, err
    if status == 2:
        assert err.count("\n") == 1, err
    for needle in needles:
        assert needle in err, err
    if where is not None:
        assert sorted(where.rglob("*")) == before
    return err


# --- the shared extrapolation ------------------------------------------------------------


def test_extrapolation_is_exact_for_a_linear_cost(monkeypatch):
    """t = P (a + b S) is recovered exactly from two pilot sizes (closed form)."""
    a, b = 0.02, 3e-6
    monkeypatch.setattr(duration, "time_pilot", lambda pilot, p, s: p * (a + b * s))
    for poses, samples in [(1, 10**7), (288, 10**6), (13440, 10**9)]:
        seconds = duration.check_duration(
            lambda p, s: None, poses=poses, samples=samples, yes=True, command="x"
        )
        assert seconds == pytest.approx(poses * (a + b * samples), rel=1e-12)


def test_batched_extrapolation_is_exact_for_a_bilinear_cost(monkeypatch):
    """t = a + b p + c s + d p s per call (samples shared by a call's poses) is recovered
    exactly from the pilot's four sizes (closed form), times the number of calls."""
    a, b, c, d = 0.05, 2e-3, 4e-7, 3e-8
    monkeypatch.setattr(duration, "time_pilot", lambda pilot, p, s: a + b * p + c * s + d * p * s)
    for poses, samples, calls in [(2025, 100_000, 1), (13440, 100_000, 35), (3, 10**6, 1), (500, 3000, 2)]:
        seconds, _, _ = duration.batched_estimate(
            lambda p, s: None, poses=poses, samples=samples, calls=calls
        )
        batch = poses / calls
        assert seconds == pytest.approx(calls * (a + b * batch + c * samples + d * batch * samples), rel=1e-9)


def test_small_requests_run_no_pilot_and_failing_pilots_defer(monkeypatch):
    calls = fake_timing(monkeypatch, 1.0)
    small = duration.PILOT_FROM - 1
    assert duration.check_duration(lambda p, s: None, poses=1, samples=small, yes=False, command="x") is None
    assert duration.check_duration(lambda p, s: None, poses=5, samples=None, yes=False, command="x") is None
    assert calls == []

    def broken(p, s):
        raise BadRegionError("no point of the region is reachable")

    monkeypatch.setattr(duration, "time_pilot", lambda pilot, p, s: pilot(p, s))
    assert duration.check_duration(broken, poses=10, samples=10**9, yes=False, command="x") is None


def test_over_an_hour_needs_yes_and_over_a_minute_is_announced(monkeypatch, capsys):
    fake_timing(monkeypatch, 1e-6)  # 1 us per pose-sample
    pilot = lambda p, s: None  # noqa: E731
    with pytest.raises(InvalidParameterError, match="yes=True") as info:
        duration.check_duration(pilot, poses=100, samples=10**8, yes=False, command="gri")  # 10^4 s
    assert "2.8 h" in str(info.value) and "100 poses" in str(info.value)
    assert duration.check_duration(pilot, poses=100, samples=10**8, yes=True, command="gri") > 3600
    capsys.readouterr()
    seconds = duration.check_duration(pilot, poses=100, samples=10**6, yes=False, command="gri")  # 100 s
    assert seconds == pytest.approx(100.0)
    assert "estimated time 100 s" in capsys.readouterr().err
    assert duration.check_duration(pilot, poses=10, samples=10**6, yes=False, command="gri") == 10.0
    assert capsys.readouterr().err == ""  # 10 s: not announced


# --- every command ------------------------------------------------------------------------


@pytest.mark.parametrize(
    "argv, poses",
    [
        (["pf", "paper_3r", "--q", "0.3,-1.0,-1.2", "--samples", "1e9"], "1 pose "),
        (["gri", "paper_3r", "--paper-torus", "0.1,0.15", "--n", "2,3,4", "--samples", "1e9"], "24 poses"),
        (
            ["sweep", str(ROOT / "examples/studies/paper_3r_sweep.toml"), "--samples", "1e9"],
            "13440 poses",  # 35 designs x 3x8x16 torus points
        ),
        (["view", "paper_3r", "--points", "50", "--samples", "1e9", "--html", "OUT/v.html"], "50 poses"),
        (["task", "ur5", "--trajectory", str(TRAJECTORY), "--samples", "1e9"], "50 poses"),
        (["sensitivity", "paper_3r", "--q", "0.3,-1.0,-1.2", "--samples", "1e9"], "1 pose "),
        (
            ["sensitivity", "paper_3r", "--paper-torus", "0.1,0.15", "--n", "2,2,2", "--samples", "1e9"],
            "8 poses",
        ),
        (["paper", "3r", "--quick", "--samples", "1e9", "--out", "OUT/r"], "poses"),
        (["paper", "5r", "--quick", "--samples", "1e9", "--out", "OUT/r"], "poses and 36 designs"),
        (["paper", "cpm", "--quick", "--samples", "1e9", "--out", "OUT/r"], "poses and 8 designs"),
        (["paper", "readings", "--quick", "--samples", "1e9", "--out", "OUT/r"], "poses and 6 readings"),
    ],
    ids=[
        "pf",
        "gri",
        "sweep",
        "view",
        "task",
        "sensitivity-q",
        "sensitivity-region",
        "paper-3r",
        "paper-5r",
        "paper-cpm",
        "paper-readings",
    ],
)
def test_every_command_asks_for_yes_over_an_hour(monkeypatch, capsys, tmp_path, argv, poses):
    calls = fake_timing(monkeypatch, 1e-4)  # >= 10^5 s for every request below
    argv = [a.replace("OUT", str(tmp_path)) for a in argv]
    err = one_line(capsys, argv, "--yes", poses, "from a timed pilot", where=tmp_path)
    assert calls and all(s <= 4 * duration.PILOT_SAMPLES for _, s in calls)
    assert argv[0] in err


def test_gri_with_yes_runs_and_announces(monkeypatch, capsys):
    """A small request forced through the pilot (PILOT_FROM = 1) with a fake 2-hour estimate:
    refused without --yes, run and announced with it (and, far off, reported after the run)."""
    monkeypatch.setattr(duration, "PILOT_FROM", 1)
    fake_timing(monkeypatch, 1.0)  # 1 s per pose-sample: 24 poses x 400 samples = 9600 s
    argv = ["gri", "paper_3r", "--paper-torus", "0.1,0.15", "--n", "2,3,4", "--samples", "400"]
    one_line(capsys, argv, "--yes", "2.7 h")
    err = one_line(capsys, [*argv, "--yes"], "estimated time 2.7 h", "the estimated 2.7 h", status=0)
    assert err.count("\n") == 2


def test_paper_with_yes_runs_and_announces(monkeypatch, capsys, tmp_path):
    """``paper cpm`` at its smallest with a fake estimate over an hour: refused without --yes
    (nothing written), run and announced with it (and reported far off after the run); the
    rebuild of the finished result runs no pilot (nothing is left to compute)."""
    fake_timing(monkeypatch, 0.5)  # 0.5 s a pose-sample: 1 design x 2000 samples = 1000 s, 8 designs
    out = tmp_path / "r"
    argv = ["paper", "cpm", "--quick", "--quiet", "--samples", "1000", "--out", str(out)]
    one_line(capsys, argv, "--yes", "paper cpm with --samples 1000", "8 designs", "2.2 h", where=tmp_path)
    err = one_line(capsys, [*argv, "--yes"], "pinclear paper cpm: estimated time 2.2 h", status=0)
    assert "pinclear paper cpm: the run took" in err and "the estimated 2.2 h" in err  # far off
    assert err.count("\n") == 2 and (out / "summary.json").is_file()
    calls = fake_timing(monkeypatch, 0.5)
    assert one_line(capsys, argv, status=0) == "" and calls == []


# --- memory: the view's clouds and CSV point sets -----------------------------------------


def test_view_points_and_q_grid_are_sized_before_allocation(capsys, tmp_path):
    out = str(tmp_path / "v.html")
    one_line(
        capsys,
        ["view", "paper_3r", "--points", "100000000", "--memory-budget", "64M", "--html", out],
        "--points 100000000",
        "64 MiB",
        "lower --points",
        where=tmp_path,
    )
    one_line(
        capsys,
        ["view", "paper_3r", "--q-grid", "1000", "--memory-budget", "64M", "--html", out],
        "1000x1000x1000 = 1000000000 points",
        "lower --q-grid",
        where=tmp_path,
    )


def test_csv_point_files_are_sized_before_parsing(capsys, tmp_path):
    csv = tmp_path / "pts.csv"
    rows = 3000
    csv.write_text("".join(f"0.1,0.0,{0.01 * (k % 7):.3f}\n" for k in range(rows)))
    err = one_line(
        capsys,
        ["gri", "paper_3r", "--points", str(csv), "--memory-budget", "1M"],
        "pts.csv",
        f"{rows + 1} rows",
        "use fewer points",
        where=tmp_path,
    )
    assert "memory budget of 1 MiB" in err


def test_point_sets_are_sized_against_the_budget():
    pts = np.zeros((200, 3))
    with use_budget("1M"):
        with pytest.raises(MemoryBudgetError, match="200 points"):
            PointSet(pts)
        assert PointSet(pts[:20]).points.shape == (20, 3)  # 20 x 16 KiB fits 1 MiB


# --- the examples' --help -------------------------------------------------------------------

EXAMPLES = sorted(p for p in (ROOT / "examples").glob("*.py"))


@pytest.mark.parametrize("script", EXAMPLES, ids=[p.name for p in EXAMPLES])
def test_example_help_describes_every_argument(script):
    """``--help`` exits 0 without running anything and every argument has a help text."""
    import argparse
    import importlib.util

    proc = subprocess.run(
        [sys.executable, str(script), "--help"], capture_output=True, text=True, timeout=120, cwd=ROOT
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("usage:"), proc.stdout
    spec = importlib.util.spec_from_file_location(f"_example_{script.stem}", script)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)  # the scripts only run under __main__
    parsers = []
    real = argparse.ArgumentParser.parse_args

    def capture(self, args=None, namespace=None):
        parsers.append(self)
        raise SystemExit(0)

    argparse.ArgumentParser.parse_args = capture
    try:
        entry = getattr(mod, "_args", None) or mod.main
        with pytest.raises(SystemExit):
            entry([]) if entry.__code__.co_argcount else entry()
    finally:
        argparse.ArgumentParser.parse_args = real
    assert parsers, f"{script.name} builds no argument parser"
    for action in parsers[0]._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        assert action.help and len(action.help) > 10, (script.name, action.dest)
        if action.dest in ("samples", "seed", "size", "point"):
            assert any(w in action.help for w in ("count", "[px]", "[m]", "integer")), action.help
