"""Turn one mutmut junit report into a text report (scripts/mutation), or sum the reports.

    mutation_report.py MODULE REPORT.xml SECONDS COMMIT -> killed share, each survivor's diff
    mutation_report.py --summary DIRECTORY         -> one line per module and the total
"""

from __future__ import annotations

import sys
import xml.etree.ElementTree as ET
from pathlib import Path


def classify(report: Path) -> tuple[int, list[tuple[str, str, str]]]:
    """(killed, [(status, mutant, diff) of every mutant not killed])."""
    killed, others = 0, []
    try:
        root = ET.parse(report).getroot()
    except (OSError, ET.ParseError):   # mutmut was stopped before it wrote a report
        return 0, []
    for case in root.iter("testcase"):
        problem = next((e for e in case if e.tag in ("failure", "error", "skipped")), None)
        if problem is None or problem.get("message") == "ok_suspicious":
            killed += 1   # ok_suspicious: killed, but slower than the unmutated run
            continue
        status = problem.get("message") or problem.tag
        others.append((status, case.get("name", ""), problem.text or ""))
    return killed, others


def module_report(module: str, report: Path, seconds: int, commit: str) -> str:
    killed, others = classify(report)
    untested = [o for o in others if o[0] in ("untested", "skipped")]
    tested = [o for o in others if o not in untested]
    total = killed + len(tested)
    share = killed / total if total else 0.0
    survived = [o for o in tested if o[0] == "bad_survived"]
    lines = [f"{module}: {killed}/{total} killed ({share:.1%}), {len(survived)} survived, "
             f"{len(tested) - len(survived)} timed out, {len(untested)} not run, {seconds} s, "
             f"commit {commit}"]
    for status, name, diff in tested:
        lines += ["", f"{name} [{status}]", diff.strip()]
    return "\n".join(lines) + "\n"


def summary(directory: Path) -> str:
    lines, killed_sum, total_sum = [], 0, 0
    for text in sorted(directory.glob("*.txt")):
        if text.name == "summary.txt":
            continue
        first = text.read_text(encoding="utf-8").splitlines()[0]
        lines.append(first)
        fraction = first.split(": ", 1)[1].split(" ", 1)[0]
        killed, total = (int(x) for x in fraction.split("/"))
        killed_sum, total_sum = killed_sum + killed, total_sum + total
    share = killed_sum / total_sum if total_sum else 0.0
    lines.append(f"total: {killed_sum}/{total_sum} killed ({share:.1%})")
    return "\n".join(lines) + "\n"


def main(argv: list[str]) -> int:
    if argv[:1] == ["--summary"]:
        sys.stdout.write(summary(Path(argv[1])))
    else:
        module, report, seconds, commit = argv
        sys.stdout.write(module_report(module, Path(report), int(seconds), commit))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
