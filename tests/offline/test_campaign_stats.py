"""A campaign's figures from rows built by hand (issue 15): Wilson interval, worst cases,
sensitivities, envelope, and the report that shows them."""

from __future__ import annotations

import math

import pytest

from fwid.offline.campaign import stats
from fwid.offline.campaign.report import write_report
from fwid.offline.campaign.spec import Campaign, Distribution, Kind, ManoeuvreEntry


@pytest.mark.parametrize(("failures", "n", "low", "high"), [
    (81, 263, 0.2553, 0.3662),     # Newcombe (1998), Stat. Med. 17:857, table I, method 3
    (15, 148, 0.0624, 0.1605),
    (0, 20, 0.0, 0.1611),
    (1, 29, 0.0061, 0.1718),
])
def test_wilson_interval_matches_newcombes_table(failures, n, low, high):
    assert stats.wilson(failures, n) == pytest.approx((low, high), abs=6e-5)


def row(case_id, manoeuvre="fishhook", speed=50.0, mu=1.0, mass=1.0, ltr=0.5, beta=2.0,
        verdict="pass", status="ok"):
    return {"case_id": case_id, "manoeuvre": manoeuvre, "speed_kph": speed,
            "direction": "left", "friction_scale": mu, "mass_scale": mass, "status": status,
            "verdict": verdict if status == "ok" else "error", "active_verdict": verdict,
            "active_max_true_ltr": ltr, "active_max_sideslip_deg": beta,
            "active_entry_speed_kph": speed, "active_outcome": "stable",
            "command": f"fwid-offline campaign c.yaml --case {case_id}"}


ROWS = [
    row(0, speed=50, mu=1.0, mass=0.9, ltr=0.50),
    row(1, speed=50, mu=1.0, mass=1.1, ltr=0.60),
    row(2, speed=60, mu=1.0, mass=1.0, ltr=0.70),
    row(3, speed=60, mu=1.0, mass=1.2, ltr=0.95, verdict="fail"),
    row(4, speed=70, mu=1.0, mass=0.95, ltr=0.80),                  # passes above a failure
    row(5, speed=50, mu=0.5, mass=1.0, ltr=0.40, beta=12.0, verdict="fail"),
    row(6, speed=40, mu=0.5, mass=1.0, ltr=0.30),
    row(7, speed=40, mu=0.5, status="error"),
    row(8, manoeuvre="straight_line", verdict="n/a", ltr=0.0, beta=0.0),
]


def test_failure_rates_count_errors_and_unjudged_apart():
    rates = {r.manoeuvre: r for r in stats.failure_rates(ROWS)}
    fishhook = rates["fishhook"]
    assert (fishhook.judged, fishhook.failures, fishhook.errors) == (7, 2, 1)
    assert (fishhook.low, fishhook.high) == stats.wilson(2, 7)
    line = rates["straight_line"]
    assert (line.judged, line.unjudged) == (0, 1) and math.isnan(line.rate)


def test_worst_cases_are_failures_first_then_by_ltr():
    assert [r["case_id"] for r in stats.worst(ROWS, 4)] == [3, 5, 4, 2]


def test_sensitivity_is_spearmans_rho_of_the_varied_parameters():
    rho = stats.sensitivities(ROWS, ["friction_scale", "mass_scale"])["fishhook"]
    assert set(rho) == {"speed_kph", "friction_scale", "mass_scale"}
    # by hand: mass ranks (1, 6, 4, 7, 2, 4, 4) (ties averaged), LTR ranks (3, 4, 5, 7, 6, 2, 1),
    # deviations from 4: sum of products 8, sums of squares 26 and 28
    assert rho["mass_scale"]["max_true_ltr"] == pytest.approx(8 / math.sqrt(26 * 28), abs=1e-12)
    assert rho["friction_scale"]["max_true_ltr"] > 0.5      # the low-mu runs are slower, lower
    assert "mass_scale" not in stats.sensitivities(ROWS, ["mass_scale"])["straight_line"]


def test_envelope_is_the_highest_speed_every_case_passes_up_to_and_the_spread():
    lines = {(e.manoeuvre, e.friction): e for e in stats.envelope(ROWS)}
    dry, wet = lines[("fishhook", 1.0)], lines[("fishhook", 0.5)]
    assert (dry.cases, dry.all_pass_up_to, dry.any_pass_up_to) == (5, 50.0, 70.0)
    assert (wet.cases, wet.all_pass_up_to, wet.any_pass_up_to) == (2, 40.0, 40.0)
    assert ("straight_line", 1.0) not in lines


def test_cells_group_by_the_campaign_speed_not_the_measured_entry_speed():
    measured = {**row(0, speed=60.0), "active_entry_speed_kph": 59.7}
    from_file = {**row(1, speed=None), "active_entry_speed_kph": 64.2}
    assert stats.nominal_speed(measured) == 60.0
    assert stats.nominal_speed(from_file) == 64.2
    lines = stats.envelope([measured, {**row(2, speed=60.0), "active_entry_speed_kph": 60.3}])
    assert [(e.cases, e.all_pass_up_to) for e in lines] == [(2, 60.0)]


def test_report_has_every_section_and_its_plot(tmp_path):
    campaign = Campaign("c", 1, 1, (ManoeuvreEntry("fishhook"),), parameters={
        "friction_scale": Distribution(Kind.GRID, values=(1.0, 0.5)),
        "mass_scale": Distribution(Kind.UNIFORM, low=0.9, high=1.2)})
    text = write_report(campaign, ROWS, tmp_path).read_text()
    for heading in ("Failure rate per manoeuvre", "worst cases", "Sensitivities", "Envelope"):
        assert heading in text
    assert "| fishhook | 7 | 2 | 0.286 |" in text
    assert "`fwid-offline campaign c.yaml --case 3`" in text
    assert (tmp_path / "report.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
