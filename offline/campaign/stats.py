"""A campaign's figures from its rows: failure rates, worst cases, sensitivities, envelope.

- Failure rate per manoeuvre over the cases with a pass/fail verdict, with the Wilson score
  interval (95 %): unlike the normal approximation it stays inside 0..1 and is not zero-width
  at 0 or n failures, which is where a controller's sign-off sits (Newcombe 1998, method 3).
  Errors and timeouts are counted apart, never as passes or failures.
- Worst cases: failures first, then by max |LTR|, then by max |sideslip|.
- Sensitivity: Spearman's rank correlation of each parameter that varies (and the entry speed)
  with max |LTR| and max |sideslip|, per manoeuvre: monotone effects, whatever their shape.
- Envelope: per manoeuvre and road friction, the highest entry speed up to which every case
  passed, and the highest at which any passed (the spread the other parameters make).
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass

import numpy as np
from scipy import stats

from fwid.offline.campaign.case import Row

Z95 = 1.959963984540054
RESPONSES = ("max_true_ltr", "max_sideslip_deg")


def wilson(failures: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of the proportion failures / n."""
    if n == 0:
        return 0.0, 1.0
    p = failures / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def mode_of(row: Row) -> str:
    return "active" if "active_verdict" in row and row["active_verdict"] is not None \
        else "passive"


def metric(row: Row, name: str) -> float:
    return float(row[f"{mode_of(row)}_{name}"])  # type: ignore[arg-type]


def ok_rows(rows: list[Row]) -> list[Row]:
    return [r for r in rows if r["status"] == "ok"]


@dataclass(frozen=True)
class FailureRate:
    manoeuvre: str
    judged: int
    failures: int
    unjudged: int        # ok, but the manoeuvre has no pass/fail rule
    errors: int          # raised or timed out
    low: float
    high: float

    @property
    def rate(self) -> float:
        return self.failures / self.judged if self.judged else math.nan


def failure_rates(rows: list[Row]) -> list[FailureRate]:
    by: dict[str, list[Row]] = defaultdict(list)
    for r in rows:
        by[str(r["manoeuvre"])].append(r)
    rates = []
    for manoeuvre, group in by.items():
        verdicts = [str(r["verdict"]) for r in group]
        judged = sum(v in ("pass", "fail") for v in verdicts)
        failures = verdicts.count("fail")
        rates.append(FailureRate(manoeuvre, judged, failures,
                                 sum(r["status"] == "ok" and r["verdict"] not in ("pass", "fail")
                                     for r in group),
                                 sum(r["status"] != "ok" for r in group),
                                 *wilson(failures, judged)))
    return rates


def worst(rows: list[Row], count: int = 10) -> list[Row]:
    return sorted(ok_rows(rows), key=lambda r: (r["verdict"] != "fail",
                                               -metric(r, "max_true_ltr"),
                                               -metric(r, "max_sideslip_deg")))[:count]


def varied(rows: list[Row], parameters: list[str]) -> list[str]:
    """The parameters (and speed_kph) that take more than one value in ``rows``."""
    return [p for p in ["speed_kph", *parameters]
            if len({r[p] for r in rows if r[p] is not None}) > 1]


def sensitivities(rows: list[Row], parameters: list[str]
                  ) -> dict[str, dict[str, dict[str, float]]]:
    """manoeuvre -> parameter -> response -> Spearman's rho (ok cases only)."""
    by: dict[str, list[Row]] = defaultdict(list)
    for r in ok_rows(rows):
        by[str(r["manoeuvre"])].append(r)
    result: dict[str, dict[str, dict[str, float]]] = {}
    for manoeuvre, group in by.items():
        result[manoeuvre] = {}
        for p in varied(group, parameters):
            x = np.array([float(r[p]) for r in group])  # type: ignore[arg-type]
            result[manoeuvre][p] = {
                response: float(stats.spearmanr(x, [metric(r, response) for r in group])[0])
                if len(group) > 2 else math.nan for response in RESPONSES}
    return result


def nominal_speed(row: Row) -> float:
    """km/h: the campaign's entry speed for the case, or the manoeuvre file's as measured."""
    given = row["speed_kph"]
    return metric(row, "entry_speed_kph") if given is None else float(given)  # type: ignore


def friction_of(row: Row) -> float:
    """The case's road friction, in steps of 0.05 (the nominal 1.0 where not a parameter)."""
    value = row.get("friction_scale")
    return round(float(value) * 20) / 20 if value is not None else 1.0  # type: ignore[arg-type]


@dataclass(frozen=True)
class EnvelopeLine:
    manoeuvre: str
    friction: float
    cases: int
    all_pass_up_to: float | None     # km/h: every case at this speed and below passed
    any_pass_up_to: float | None     # km/h: the highest speed at which some case passed


def envelope(rows: list[Row]) -> list[EnvelopeLine]:
    cells: dict[tuple[str, float], dict[float, list[str]]] = defaultdict(lambda: defaultdict(list))
    for r in ok_rows(rows):
        if r["verdict"] in ("pass", "fail"):
            cells[(str(r["manoeuvre"]), friction_of(r))][nominal_speed(r)].append(
                str(r["verdict"]))
    lines = []
    for (manoeuvre, friction), by_speed in sorted(cells.items()):
        all_pass = None
        for speed in sorted(by_speed):
            if "fail" in by_speed[speed]:
                break
            all_pass = speed
        passing = [v for v, verdicts in by_speed.items() if "pass" in verdicts]
        lines.append(EnvelopeLine(manoeuvre, friction, sum(map(len, by_speed.values())),
                                  all_pass, max(passing) if passing else None))
    return lines
