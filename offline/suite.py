"""The standard manoeuvre suite, passive versus controlled, over a pool of processes.

Speeds: fishhook 65 km/h both directions (the paper's case); ISO 3888-2 45-60 km/h (the paper
reports 45 km/h and above); ISO 3888-1 60-80 km/h; FMVSS 126 sine with dwell at 80 km/h with the
largest amplitude factor of the test's series (6.5 x the 0.3 g angle, the manoeuvre file's);
step steer 80 km/h; constant-radius ramp; straight acceleration and braking.
"""

from __future__ import annotations

import multiprocessing
import sys
from collections.abc import Callable, Iterable
from pathlib import Path

from fwid.offline.progress import ProgressBar
from fwid.offline.runner import Case, CaseResult, run_case

PROCESSES = 2     # the CI machine's cores

SUITE: tuple[Case, ...] = (
    Case("fishhook", 65.0, "left"),
    Case("fishhook", 65.0, "right"),
    Case("iso3888_2", 45.0),
    Case("iso3888_2", 50.0),
    Case("iso3888_2", 55.0),
    Case("iso3888_2", 60.0),
    Case("iso3888_1", 60.0),
    Case("iso3888_1", 70.0),
    Case("iso3888_1", 80.0),
    Case("sine_with_dwell", 80.0, "left"),
    Case("step_steer", 80.0),
    Case("constant_radius"),
    Case("straight_acceleration"),
    Case("straight_braking"),
)


def _work(job: tuple[Case, Path | None]) -> CaseResult:
    case, out = job
    return run_case(case, out)


def run_cases(cases: Iterable[Case], out: Path | None, processes: int = PROCESSES,
              label: str = "runs", on_result: Callable[[CaseResult], None] | None = None
              ) -> list[CaseResult]:
    """Every case (both modes each) on ``processes`` workers; results in the cases' order.
    A progress bar counts finished cases on stderr."""
    cases = list(cases)
    bar = ProgressBar(len(cases), label, unit="cases")
    bar(0)
    results: list[CaseResult | None] = [None] * len(cases)
    jobs = [(case, out) for case in cases]
    if processes <= 1:
        iterator = ((i, _work(job)) for i, job in enumerate(jobs))
        results = _collect(iterator, results, bar, on_result)
    else:
        with multiprocessing.get_context("fork").Pool(processes) as pool:
            iterator = pool.imap_unordered(_indexed, list(enumerate(jobs)))
            results = _collect(iterator, results, bar, on_result)
    bar.finish()
    return [r for r in results if r is not None]


def _indexed(item: tuple[int, tuple[Case, Path | None]]) -> tuple[int, CaseResult]:
    index, job = item
    return index, _work(job)


def _collect(iterator, results, bar, on_result):
    for done, (index, result) in enumerate(iterator, start=1):
        results[index] = result
        verdicts = " ".join(f"{m}:{r.verdict}" for m, r in result.metrics.items())
        bar(done, f"{result.case.label} {verdicts}")
        if on_result is not None:
            on_result(result)
    return results


def run_suite(out: Path, processes: int = PROCESSES, cases: Iterable[Case] = SUITE
              ) -> tuple[list[CaseResult], dict[str, Path]]:
    from fwid.offline.report import write_report

    results = run_cases(cases, out / "plots", processes, label="suite")
    paths = write_report(results, out, "Manoeuvre suite: passive versus controlled (offline "
                         "lockstep)", preamble=__doc__ or "")
    print(f"suite: {len(results)} cases, report {paths['report']}", file=sys.stderr)
    return results, paths
