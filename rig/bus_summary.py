"""What crossed the bus: per-message counts, measured cycle times and contract verdicts."""

from __future__ import annotations

import itertools
import statistics
from collections import Counter, defaultdict
from dataclasses import dataclass

import can

from fwid.dbc.contract import Contract, FrameChecker, Verdict


@dataclass(frozen=True)
class MessageFigures:
    name: str
    count: int
    dbc_cycle: float            # s
    median_period: float        # s (nan with fewer than two frames)
    p99_period: float
    verdicts: dict[str, int]


def summarise(frames: list[can.Message], contract: Contract | None = None
              ) -> dict[str, MessageFigures]:
    contract = contract or Contract()
    checker = FrameChecker(contract)
    times: defaultdict[str, list[float]] = defaultdict(list)
    verdicts: defaultdict[str, Counter[str]] = defaultdict(Counter)
    for frame in frames:
        decoded = checker.check(frame.arbitration_id, frame.data)
        name = decoded.name or f"0x{frame.arbitration_id:03X}"
        times[name].append(frame.timestamp)
        verdicts[name][decoded.verdict.value] += 1
    figures = {}
    for name, stamps in times.items():
        periods = sorted(b - a for a, b in itertools.pairwise(stamps))
        spec = contract.messages.get(name)
        figures[name] = MessageFigures(
            name=name,
            count=len(stamps),
            dbc_cycle=spec.cycle_time if spec else float("nan"),
            median_period=statistics.median(periods) if periods else float("nan"),
            p99_period=periods[int(0.99 * (len(periods) - 1))] if periods else float("nan"),
            verdicts=dict(verdicts[name]),
        )
    return figures


def format_table(figures: dict[str, MessageFigures]) -> str:
    lines = [f"{'message':<18} {'frames':>7} {'DBC ms':>7} {'median ms':>10} {'p99 ms':>8}  "
             "verdicts"]
    for fig in sorted(figures.values(), key=lambda f: f.name):
        good = fig.verdicts.get(Verdict.OK.value, 0) + fig.verdicts.get(Verdict.FIRST.value, 0)
        bad = {k: v for k, v in fig.verdicts.items() if k not in ("ok", "first")}
        lines.append(f"{fig.name:<18} {fig.count:>7} {fig.dbc_cycle * 1e3:>7.0f} "
                     f"{fig.median_period * 1e3:>10.2f} {fig.p99_period * 1e3:>8.2f}  "
                     f"{good} ok" + (f", {bad}" if bad else ""))
    return "\n".join(lines)
