"""Report generation writes its files (a small case), the CLI's run command writes figures and
plots, and the sweep's bisection and monotonicity check behave on a scripted verdict."""

from __future__ import annotations

import json
import math
import re

import pytest

from fwid.offline import sweep
from fwid.offline.cli import main
from fwid.offline.runner import Case, run_case
from fwid.offline.suite import run_suite


def test_suite_report_writes_markdown_csv_json_and_plots(tmp_path):
    cases = [Case("iso3888_2", 45.0), Case("straight_braking", 60.0, modes=("passive",))]
    results, paths = run_suite(tmp_path, processes=1, cases=cases)
    report = paths["report"].read_text()
    assert "| iso3888_2_45kph_left |" in report
    assert "real-time factor" in report
    # Every markdown table row has its header's column count (no stray "|" in a cell).
    tables, current = [], []
    for line in [*report.splitlines(), ""]:
        if line.startswith("|"):
            current.append(len(re.findall(r"(?<!\\)\|", line)))
        elif current:
            tables.append(current)
            current = []
    assert len(tables) >= 3 and all(len(set(t)) == 1 for t in tables)
    for plot in results[0].plots:       # comparison + path/cones for the lane change
        assert plot.exists() and plot.stat().st_size > 10_000
        assert f"]({plot.relative_to(tmp_path)})" in report
    assert len(results[0].plots) == 2
    rows = json.loads(paths["json"].read_text())
    assert [r["mode"] for r in rows] == ["passive", "active", "passive"]
    # Filled in (a speed figure is a benchmark's, not a test's: under load 6 on 2 cores the
    # lockstep run was slower than real time and "> 1" failed).
    assert all(math.isfinite(r["real_time_factor"]) and r["real_time_factor"] > 0.0
               for r in rows)
    header = paths["csv"].read_text().splitlines()[0].split(",")
    assert {"verdict", "max_true_ltr", "mode_time_ROLLOVER_PREVENTION"} <= set(header)


def test_cli_run_prints_the_table_and_writes_files(tmp_path, capsys):
    code = main(["run", "straight_braking", "--speed-kph", "50", "--mode", "passive",
                 "--mismatch", "mass_scale=1.1", "--out", str(tmp_path)])
    assert code == 0
    out = capsys.readouterr()
    assert "speed loss km/h" in out.out and "real-time factor" in out.out
    assert "[" in out.err and "100%" in out.err          # the progress bar
    label = "straight_braking_50kph_left_mass_scale1.1"
    for suffix in (".csv", ".json", ".png"):
        assert (tmp_path / f"{label}{suffix}").exists()


def test_cli_rejects_an_unknown_mismatch_key(capsys):
    assert main(["run", "fishhook", "--mismatch", "weight=2"]) == 2
    assert "mass_scale" in capsys.readouterr().err


def test_cli_run_uses_a_calibration_copy_of_the_controller_tuning(tmp_path, monkeypatch, capsys):
    """--controller FILE: the controlled run uses that file. With the rollover entry threshold
    above any reachable LTR the 65 km/h fishhook never enters ROLLOVER_PREVENTION, which it
    does with config/controller.yaml."""
    from fwid.config.vehicle import CONFIG_DIR
    from fwid.offline import runner

    monkeypatch.setattr(runner, "_CONFIGS", None)   # the file's tuning stays in this test
    text = (CONFIG_DIR / "controller.yaml").read_text()
    assert "  ltr_enter: 0.70 " in text and "  ltr_full_intervention: 0.80 " in text
    calibration = tmp_path / "controller.yaml"
    calibration.write_text(text.replace("  ltr_enter: 0.70 ", "  ltr_enter: 1.50 ").replace(
        "  ltr_full_intervention: 0.80 ", "  ltr_full_intervention: 1.60 "))
    args = ["run", "fishhook", "--speed-kph", "65", "--mode", "active"]
    rollover = []
    for extra, out in (([], "default"), (["--controller", str(calibration)], "copy")):
        assert main([*args, *extra, "--out", str(tmp_path / out)]) == 0
        row, = json.loads(next((tmp_path / out).glob("*.json")).read_text())
        rollover.append(row["mode_time_ROLLOVER_PREVENTION"])
    assert rollover[0] > 0.5 and rollover[1] == 0.0
    assert f"controller tuning: {calibration}" in capsys.readouterr().out


def test_cli_run_rejects_a_controller_file_off_its_schema(tmp_path, monkeypatch, capsys):
    from fwid.config.vehicle import CONFIG_DIR
    from fwid.offline import runner

    monkeypatch.setattr(runner, "_CONFIGS", None)
    bad = tmp_path / "controller.yaml"
    bad.write_text((CONFIG_DIR / "controller.yaml").read_text().replace(
        "  ltr_enter: 0.70 ", "  ltr_entry: 0.70 "))
    assert main(["run", "fishhook", "--controller", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "ltr_entry" in err[0]


def test_cli_run_rejects_a_tuning_that_plans_faster_than_the_limiter(tmp_path, monkeypatch,
                                                                      capsys):
    """A copy the daemon would refuse at start (its MPC planning increments the safety limiter
    clips) is refused offline too, before any run."""
    from fwid.config.vehicle import CONFIG_DIR
    from fwid.offline import runner

    monkeypatch.setattr(runner, "_CONFIGS", None)
    text = (CONFIG_DIR / "controller.yaml").read_text()
    assert "  torque_rate_max: 10000.0 " in text
    fast = tmp_path / "controller.yaml"
    fast.write_text(text.replace("  torque_rate_max: 10000.0 ", "  torque_rate_max: 20000.0 "))
    assert main(["run", "fishhook", "--controller", str(fast)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "mpc.torque_rate_max: 20000.0 N m/s is above" in err[0], err


def test_run_case_without_out_writes_nothing(tmp_path):
    result = run_case(Case("straight_braking", 40.0, modes=("active",)))
    assert result.plots == [] and set(result.metrics) == {"active"}


@pytest.mark.parametrize(("threshold", "expected"), [(57.3, 57.3), (10.0, None), (200.0, 120.0)])
def test_bisection_finds_a_single_threshold(monkeypatch, threshold, expected):
    monkeypatch.setattr(sweep, "verdict_at",
                        lambda spec, v: ("pass" if v <= threshold else "fail", 10.0))
    r = sweep.run_sweep(sweep.SweepSpec("fishhook", tolerance=0.5, grid_step=5.0))
    if expected is None:
        assert r.highest_pass is None and r.lowest_fail == 30.0
    elif expected == 120.0:
        assert r.highest_pass == 120.0 and r.lowest_fail is None
    else:
        assert r.highest_pass <= threshold < r.lowest_fail
        assert r.lowest_fail - r.highest_pass <= 0.5
    assert r.monotone


def test_grid_check_reports_a_non_monotone_verdict(monkeypatch):
    # Fails 60-80 (lift), passes again above (spins out without lift).
    monkeypatch.setattr(sweep, "verdict_at",
                        lambda spec, v: ("fail" if 60 <= v <= 80 else "pass", 10.0))
    r = sweep.run_sweep(sweep.SweepSpec("fishhook", tolerance=1.0, grid_step=5.0))
    assert r.monotone is False
    assert r.grid_highest_pass == 55.0
    assert r.grid_passes_above[0] == 85.0
    assert "NOT monotone" in sweep.grid_note(r)
    lo, hi = r.first_threshold                 # bisected inside the grid's bracket 55..60
    assert 55.0 <= lo < 60.0 and lo < hi <= 60.0 and hi - lo <= 1.0
    assert r.text.startswith(f"{lo:.1f} (fails at {hi:.1f}")
