"""``pinclear view`` compares the p_f cloud's run time with its pilot's estimate, as the
other long commands do (:func:`pinclear.execution.estimates.report_duration`).

Pilot timings are faked (``estimates.time_pilot`` is replaced) to force an estimate far
from what the real cloud takes; the fake still runs the real pilot at a tiny size.
"""

from __future__ import annotations

from pinclear.cli import main
from pinclear.execution import estimates

POINTS, SAMPLES = 50, 400


def _far_off_clock(monkeypatch, seconds: float) -> None:
    """Every pilot timing ``seconds`` x its share of the request (poses x samples)."""
    monkeypatch.setattr(estimates, "PILOT_FROM", 1)
    per_pose_sample = seconds / (POINTS * SAMPLES)

    def timed(pilot, p, s):
        pilot(min(p, 2), 16)
        return p * per_pose_sample * s

    monkeypatch.setattr(estimates, "time_pilot", timed)


def _view(tmp_path, robot: str, *extra: str) -> None:
    argv = ["view", robot, "--samples", str(SAMPLES), "--html", str(tmp_path / "v.html"), *extra]
    assert main(argv) == 0


def test_view_whose_estimate_is_far_off_reports_it_after_the_cloud(monkeypatch, capsys, tmp_path):
    """A cloud estimated at about 10 minutes that takes a second: announced before,
    reported once the cloud is computed (before the page is written)."""
    _far_off_clock(monkeypatch, 600.0)
    _view(tmp_path, "paper_3r", "--points", str(POINTS))
    err = capsys.readouterr().err
    assert "estimated time 10 min" in err, err
    assert "pinclear view: the run took" in err and "the estimated 10 min" in err, err
    assert err.index("the run took") < err.index("wrote "), err


def test_view_whose_estimate_fits_reports_nothing(monkeypatch, capsys, tmp_path):
    """The real pilot (forced on this small request): estimate and run agree, under a
    minute, so no line; nor without a pilot (a closed chain's grid has none)."""
    monkeypatch.setattr(estimates, "PILOT_FROM", 1)
    _view(tmp_path, "paper_3r", "--points", str(POINTS))
    err = capsys.readouterr().err
    assert "the run took" not in err and "wrote " in err, err
    _far_off_clock(monkeypatch, 600.0)
    _view(tmp_path, "paper_5r", "--grid", "9", "--force")
    err = capsys.readouterr().err
    assert "estimated time" not in err and "the run took" not in err, err
