"""bench/ab.py's figure parsing and comparison (the alternating runs themselves are a benchmark):
numbers are taken from figure lines by position, p50/p99 labels are not numbers, settings that
never change are printed once, and each measured figure is the median over the rounds."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

SPEC = importlib.util.spec_from_file_location(
    "bench_ab", Path(__file__).resolve().parent.parent / "bench" / "ab.py")
assert SPEC is not None and SPEC.loader is not None
ab = importlib.util.module_from_spec(SPEC)
SPEC.loader.exec_module(ab)


def test_figure_lines_give_their_numbers_by_position_and_not_the_labels():
    out = ("noise 1 2 3\n"
           "kernel compiled: full tick   p50   0.585  p99   0.818  max   1.297 ms\n"
           "  fishhook 65 km/h passive {x}: -4.5x real time\n")
    got = ab.figures(out, re.compile(r"p50|real time"))
    assert [numbers for _, numbers in got] == [[0.585, 0.818, 1.297], [65.0, -4.5]]
    assert got[0][0].format("a", "b", "c") == (
        "kernel compiled: full tick   p50   a  p99   b  max   c ms")
    assert got[1][0].format("S", "R") == "fishhook S km/h passive {x}: Rx real time"


def test_comparison_is_the_median_of_the_rounds_and_settings_print_once():
    base = [[65.0, 1.0], [65.0, 3.0], [65.0, 2.0]]
    new = [[65.0, 0.5], [65.0, 4.0], [65.0, 1.0]]
    line = ab.compared("{} km/h: {} ms", base, new)
    assert line == "65 km/h: 2 -> 1 (0.50x) [lowest 1 -> 0.5] ms"


def test_a_wider_number_leaves_the_line_the_same_figure_line():
    (narrow, _), = ab.figures("tick p50    9.44 ms", re.compile("p50"))
    (wide, _), = ab.figures("tick p50   13.53 ms", re.compile("p50"))
    (other, _), = ab.figures("tock p50   13.53 ms", re.compile("p50"))
    assert narrow != wide and ab.shape(narrow) == ab.shape(wide) != ab.shape(other)
