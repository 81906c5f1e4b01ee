"""The handwheel-rate override reaches the plant's handwheel (measured on the plant's truth), is
refused where a manoeuvre has no rate, and keeps the grid's existing keys; the step-steer
table's counts on scripted records (the runs themselves are a command: ``fwid-offline
step-steers``)."""

from __future__ import annotations

from dataclasses import asdict

import numpy as np
import pytest

from fwid.offline import grid, step_steers
from fwid.offline.cli import main
from fwid.offline.grid import GridPoint
from fwid.offline.lockstep import RunSpec, run_lockstep
from fwid.offline.runner import configs
from fwid.plant_emulator.manoeuvres import load_manoeuvre


def ramp_rate(rate: float | None, amplitude: float = 60.0) -> float:
    """deg/s of the plant's handwheel between 10 % and 90 % of a passive step steer's ramp."""
    run = run_lockstep(RunSpec("step_steer", "passive", amplitude_deg=amplitude,
                               steer_rate_dps=rate), configs())
    angle = np.degrees(run.truth.handwheel)
    start = run.truth.time[np.argmax(angle >= 0.1 * amplitude)]
    end = run.truth.time[np.argmax(angle >= 0.9 * amplitude)]
    return 0.8 * amplitude / (end - start)


def test_the_steer_rate_override_sets_the_plants_handwheel_rate():
    assert ramp_rate(100.0) == pytest.approx(100.0, rel=0.02)
    # without it, the file's rate (the handwheel moves on the driver's 10 ms steps)
    assert ramp_rate(None) == pytest.approx(load_manoeuvre("step_steer").spec.steer_rate_dps,
                                            rel=0.1)


def test_the_steer_rate_override_is_refused_where_it_means_nothing():
    with pytest.raises(ValueError, match="no handwheel rate"):
        run_lockstep(RunSpec("sine_with_dwell", steer_rate_dps=100.0), configs())
    with pytest.raises(ValueError, match="steer_rate_dps must be"):
        RunSpec("step_steer", steer_rate_dps=5000.0)


def test_a_rate_adds_to_a_grid_points_key_and_command_and_nothing_else_changes():
    plain = GridPoint("fishhook", "left", 1.0, 65.0, amplitude_deg=133.854)
    assert plain.key == "fishhook|left|mu1|65|133.9deg"      # the grid's results files resume
    step = GridPoint("step_steer", "left", 1.0, 80.0, amplitude_deg=30.0, steer_rate_dps=300.0)
    assert step.key == "step_steer|left|mu1|80|30deg|300dps"
    assert "--steer-rate-dps 300" in step.command
    assert step.case.spec("active").steer_rate_dps == 300.0
    assert step.case.label == "step_steer_80kph_30deg_300dps_left"


def record(amplitude: float, rate: float, passive: float, controlled: float,
           rollover: float) -> dict:
    point = GridPoint("step_steer", "left", 1.0, 80.0, amplitude_deg=amplitude,
                      steer_rate_dps=rate)
    alarm = rollover > 0.0 and controlled <= 0.6
    return {"key": point.key, "point": asdict(point), "modes": {
        "passive": {"max_true_ltr": passive, "verdict": "n/a"},
        "active": {"max_true_ltr": controlled, "rollover_time": rollover, "verdict": "n/a",
                   "rollover_false_alarm": alarm, "max_predicted_ltr": 0.8}}}


SCRIPTED = [record(20.0, 100.0, 0.36, 0.46, 0.0),     # rolls further, no alarm
            record(20.0, 500.0, 0.36, 0.35, 0.3),     # a false alarm both ways
            record(55.0, 500.0, 0.78, 0.43, 5.9),     # own LTR 0.43: warranted by passive's
            record(60.0, 50.0, 0.72, 0.73, 4.9)]      # within the tolerance of passive


def test_the_step_steer_counts_tell_the_two_false_alarms_and_the_roll_apart():
    records = {r["key"]: r for r in SCRIPTED}
    rows = step_steers.step_steer_rows(records)
    assert [(r.rate_dps, r.amplitude_deg) for r in rows] == [
        (50.0, 60.0), (100.0, 20.0), (500.0, 20.0), (500.0, 55.0)]
    assert [r.false_alarm for r in rows] == [False, False, True, True]
    assert [r.needless for r in rows] == [False, False, True, False]
    assert [r.rolls_further for r in rows] == [False, True, False, False]
    summary = step_steers.step_steer_summary(rows)
    assert summary.startswith("4 step steers: 2 rollover false alarms by the run's own true "
                              "|LTR|")
    assert "at 500 deg/s: 20, 55 deg; 1 by the passive car's at 500 deg/s: 20 deg;" in summary
    assert "1 where the controlled car rolls further" in summary
    assert "the most +0.100 at 20 deg, 100 deg/s" in summary
    table = step_steers.step_steer_table(rows)
    assert "| 100 | 20 | 0.360 | 0.460 | **+0.100** | 0.800 | 0.00 | no | no |" in table
    # a fishhook line of the main grid is not a step steer
    fishhook = GridPoint("fishhook", "left", 1.0, 65.0, amplitude_deg=133.854)
    records[fishhook.key] = {"key": fishhook.key, "point": asdict(fishhook), "modes": {}}
    assert len(step_steers.step_steer_rows(records)) == 4


def test_cli_step_steers_runs_its_points_and_writes_the_report_and_plot(tmp_path, monkeypatch,
                                                                         capsys):
    scripted = {(r["point"]["amplitude_deg"], r["point"]["steer_rate_dps"]): r for r in SCRIPTED}
    ran: list[str] = []

    def run_point(p: GridPoint) -> dict:
        ran.append(p.key)
        return scripted[(p.amplitude_deg, p.steer_rate_dps)]

    monkeypatch.setattr(grid, "run_point", run_point)
    assert main(["step-steers", "--out", str(tmp_path), "--processes", "1",
                 "--amplitudes", "20", "--rates", "100", "500"]) == 0
    assert ran == ["step_steer|left|mu1|80|20deg|100dps", "step_steer|left|mu1|80|20deg|500dps"]
    out = capsys.readouterr().out
    assert "2 step steers: 1 rollover false alarms" in out
    assert "1 where the controlled car rolls further" in (tmp_path / "step_steers.md").read_text()
    assert (tmp_path / "step_steers.png").stat().st_size > 10_000
