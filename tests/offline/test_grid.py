"""The grid resumes an interrupted run, and its analysis (regressions, non-monotone points, the
envelope, the FMVSS 126 series verdict) is right on scripted verdicts; the points are the
issue's. No plant runs here: the grid itself is a command (``fwid-offline grid``)."""

from __future__ import annotations

import json
from dataclasses import asdict

import pytest

from fwid.offline import envelope, grid
from fwid.offline.cli import main
from fwid.offline.grid import GridPoint


def fake_record(p: GridPoint, passive: str, active: str) -> dict:
    def mode(verdict: str) -> dict:
        score = None
        if p.manoeuvre == "sine_with_dwell":
            score = {"amplitude_deg": 20.0 * p.amplitude_factor, "factor": p.amplitude_factor,
                     "ratio_1s": 0.5 if verdict == "fail" else 0.1, "ratio_175s": 0.05,
                     "displacement": 2.0, "displacement_required": p.amplitude_factor >= 5,
                     "verdict": verdict,
                     "failures": "yaw ratio 50.0 % > 35 % at COS + 1 s" if verdict == "fail"
                     else ""}
        return {"verdict": verdict, "outcome": "stable" if verdict == "pass" else "tip-up",
                "two_wheel_lift_time": 0.0, "fmvss126": score}

    return {"key": p.key, "point": asdict(p),
            "modes": {"passive": mode(passive), "active": mode(active)}}


def records_of(line: list[tuple[GridPoint, str, str]]) -> dict[str, dict]:
    return {p.key: fake_record(p, a, b) for p, a, b in line}


def fishhook(speed: float, mu: float = 1.0, direction: str = "left") -> GridPoint:
    return GridPoint("fishhook", direction, mu, speed, amplitude_deg=133.854)


def test_the_grid_has_the_issues_points():
    points = grid.grid_points()
    keys = [p.key for p in points]
    assert len(set(keys)) == len(keys)
    fish = [p for p in points if p.manoeuvre == "fishhook"]
    assert len(fish) == 2 * 4 * 29                      # directions x mu x 30..100 by 2.5
    assert {p.mu for p in fish} == {1.0, 0.8, 0.5, 0.3}
    assert sorted({p.speed_kph for p in fish})[:3] == [30.0, 32.5, 35.0]
    assert max(p.speed_kph for p in fish) == 100.0
    iso = [p for p in points if p.manoeuvre == "iso3888_2"]
    assert len(iso) == 2 * 21 and max(p.speed_kph for p in iso) == 80.0
    series = [p for p in points if p.manoeuvre == "sine_with_dwell"]
    assert {p.direction for p in series} == {"left", "right"}
    assert all(p.mu == 1.0 and p.speed_kph == 80.0 for p in series)
    assert min(p.amplitude_factor for p in series) == 1.5


def test_an_interrupted_grid_resumes_without_rerunning_done_points(tmp_path, monkeypatch):
    points = [fishhook(v) for v in (30.0, 32.5, 35.0, 37.5)]
    results = tmp_path / "results.jsonl"
    ran: list[str] = []

    def run_point(p: GridPoint) -> dict:
        ran.append(p.key)
        return fake_record(p, "pass", "pass")

    monkeypatch.setattr(grid, "run_point", run_point)
    done = [fake_record(p, "pass", "pass") for p in points[:2]]
    results.write_text("".join(json.dumps(r) + "\n" for r in done) + '{"key": "fishh',
                       encoding="utf-8")                 # a torn line from a killed run
    records, info = grid.run_grid(points, results, processes=1)
    assert ran == [p.key for p in points[2:]]
    assert info["points_run"] == 2 and set(records) == {p.key for p in points}
    assert set(grid.load_results(results)) == {p.key for p in points}
    ran.clear()
    grid.run_grid(points, results, processes=1)
    assert ran == []


def test_regressions_and_non_monotone_points():
    recs = records_of([
        (fishhook(30.0), "pass", "pass"),
        (fishhook(32.5), "pass", "fail"),       # regression
        (fishhook(35.0), "fail", "pass"),       # controlled passes above its first failure
        (fishhook(37.5), "pass", "fail"),       # regression; passive passes again: non-monotone
        (fishhook(40.0), "fail", "fail"),
    ])
    assert [envelope.point(r).speed_kph for r in envelope.regressions(recs)] == [32.5, 37.5]
    odd = [(envelope.point(r).speed_kph, mode) for r, mode in envelope.non_monotone(recs)]
    assert sorted(odd) == [(35.0, "active"), (37.5, "passive")]
    reach = envelope.envelope(recs)[("fishhook", "left", 1.0)]
    assert reach["passive"].highest_pass == 32.5 and reach["passive"].passes_above == [37.5]
    assert reach["active"].text == "30 (passes again at 35)"
    assert envelope.counts(recs) == {"points": 5, "runs": 10, "regressions": 2,
                                     "non_monotone": 2, "false_alarms": 0}
    listed = envelope.point_list([(r, "active") for r in envelope.regressions(recs)])
    assert ("`fwid-offline run fishhook --speed-kph 32.5 --direction left --mu-scale 1 "
            "--amplitude-deg 133.854 --mode both`") in listed


@pytest.mark.parametrize(("verdicts", "text"), [
    (["pass", "pass"], ">= 32.5"), (["fail", "pass"], "< 30 (passes again at 32.5)"),
    (["pass", "fail"], "30"),
])
def test_reach_text_at_the_range_ends(verdicts, text):
    recs = records_of([(fishhook(v), "pass", x) for v, x in zip((30.0, 32.5), verdicts,
                                                                   strict=True)])
    assert envelope.envelope(recs)[("fishhook", "left", 1.0)]["active"].text == text


def test_series_verdict_names_the_first_failing_run():
    line = [(GridPoint("sine_with_dwell", "right", 1.0, 80.0, f), "fail", v)
            for f, v in ((1.5, "pass"), (2.0, "pass"), (2.5, "fail"), (3.0, "pass"),
                         (3.5, "fail"))]
    verdicts = {s.mode: s for s in envelope.series_verdicts(records_of(line))}
    assert verdicts["active"].verdict == "fail" and verdicts["active"].failed == 2
    assert verdicts["active"].first_failure["point"]["amplitude_factor"] == 2.5
    assert verdicts["passive"].failed == 5
    table = envelope.series_verdict_table(records_of(line))
    assert "| right | controlled | FAIL | 2 of 5 | 50.0 deg (2.50A) |" in table


def test_cli_grid_writes_the_report_and_the_plots(tmp_path, monkeypatch, capsys):
    points = [fishhook(30.0), fishhook(32.5), fishhook(30.0, 0.5), fishhook(32.5, 0.5),
              GridPoint("sine_with_dwell", "left", 1.0, 80.0, 1.5),
              GridPoint("sine_with_dwell", "left", 1.0, 80.0, 5.0)]
    verdicts = dict(zip([p.key for p in points], [("pass", "pass"), ("pass", "fail"),
                                                  ("fail", "pass"), ("fail", "fail"),
                                                  ("pass", "pass"), ("fail", "pass")],
                        strict=True))
    monkeypatch.setattr(grid, "grid_points", lambda: points)
    monkeypatch.setattr(grid, "run_point", lambda p: fake_record(p, *verdicts[p.key]))
    assert main(["grid", "--out", str(tmp_path), "--processes", "1"]) == 0
    out = capsys.readouterr().out
    assert "6 points (12 runs), 1 regressions, 0 non-monotone points" in out
    report = (tmp_path / "grid.md").read_text()
    assert "fishhook|left|mu1|32.5|133.9deg" in report
    assert f"Ran on: 6 points on {grid.source_commit()}." in report
    for name in ("envelope.png", "fmvss126.png"):
        assert (tmp_path / name).stat().st_size > 10_000
    # --report-only rebuilds the report from the results file and runs nothing.
    (tmp_path / "grid.md").unlink()

    def must_not_run(p: GridPoint) -> dict:
        raise AssertionError(f"ran {p.key}")

    monkeypatch.setattr(grid, "run_point", must_not_run)
    assert main(["grid", "--out", str(tmp_path), "--report-only"]) == 0
    assert "fishhook|left|mu1|32.5|133.9deg" in (tmp_path / "grid.md").read_text()


def test_false_alarms_and_prediction_errors_are_counted_per_line():
    recs = records_of([(fishhook(v), "pass", "pass") for v in (30.0, 32.5, 35.0)])
    lines_of = list(recs.values())
    figures = [  # (rollover time, false alarm, passive RMS error, controlled RMS error)
        (0.0, False, 0.05, 0.04), (0.4, True, 0.20, 0.30), (1.5, False, 0.10, float("nan"))]
    passive_ltr = (0.5, 0.7, 0.6)   # the third: rollover mode the passive car did not need
    for record, (rollover, alarm, passive, active), ltr in zip(lines_of, figures, passive_ltr,
                                                                strict=True):
        record["modes"]["passive"].update(ltr_prediction_rms_error=passive, max_true_ltr=ltr)
        record["modes"]["active"].update(rollover_time=rollover, rollover_false_alarm=alarm,
                                         ltr_prediction_rms_error=active)
    assert [envelope.point(r).speed_kph for r in envelope.false_alarms(recs)] == [32.5]
    row = envelope.prediction_table(recs).splitlines()[2]
    assert row == ("| fishhook | left | 1 | 2 of 3 | 1 (32.5) | 1 (35) | 0.100 / 0.200 | "
                   "0.170 / 0.300 |")
    for record, (step, worst, high) in zip(
            lines_of, ((10.0, 12.0, 1.0), (30.0, 45.0, 4.0), (20.0, 21.0, None)), strict=True):
        record["modes"]["active"].update(hold_torque_step_rms=step,
                                         hold_torque_step_rms_worst=worst,
                                         hold_torque_rms_above_2hz=high)
    row = envelope.smoothness_table(recs).splitlines()[2]
    assert row == "| fishhook | left | 1 | 20.0 / 30.0 | 21.0 / 45.0 | 2.5 / 4.0 |"
