"""Before and after in one run: a benchmark command run in turn on another revision and on this
tree, round after round, and the medians of every figure it prints, with their ratio.

    .venv/bin/python bench/ab.py BASE [--rounds 5] [--match REGEX] -- COMMAND ...

e.g. ``bench/ab.py b51d092 --match "full tick|real time" -- taskset -c 0 .venv/bin/python
bench/bench_controller.py``. On a shared machine of the `python` kind one run of a benchmark
and the next differ by up to 1.5x (host neighbours): figures of two commits taken minutes apart
compare the neighbours, not the commits. Alternating them, each round a pair taken seconds
apart, and taking medians over the rounds is the comparison the developers' guide asks for.
(Each figure also shows the lowest of its rounds: a process's figures can come out 1.7x slow
as a whole, for base and new alike, so a few rounds' median can still land on a slow one.)

BASE is checked out as a detached git worktree under ``.cache/ab/`` (made once, kept); its
command runs there, with the same virtual environment and ``PYTHONPATH`` naming that worktree
as the ``fwid`` package (ahead of the editable install's finder). A line of the command's
output that matches ``--match`` is a figure line; its numbers are compared position by
position, so both revisions must print the same lines.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
NUMBER = re.compile(r"(?<![\w.])-?\d+(?:\.\d+)?")   # not the 50 of p50


def base_tree(revision: str) -> tuple[Path, Path]:
    """(worktree of ``revision``, a directory whose ``fwid`` is that worktree)."""
    sha = subprocess.run(["git", "rev-parse", "--short", revision], cwd=ROOT, check=True,
                         capture_output=True, text=True).stdout.strip()
    tree = ROOT / ".cache" / "ab" / sha
    if not tree.exists():
        subprocess.run(["git", "worktree", "add", "--detach", str(tree), sha], cwd=ROOT,
                       check=True, capture_output=True)
    venv = tree / ".venv"
    if not venv.is_symlink():
        venv.symlink_to(ROOT / ".venv")   # the command's .venv/bin/python, the same one
    package_dir = ROOT / ".cache" / "ab" / f"{sha}.path"
    package_dir.mkdir(exist_ok=True)
    link = package_dir / "fwid"
    if not link.is_symlink():
        link.symlink_to(tree)
    return tree, package_dir


def figures(output: str, match: re.Pattern[str]) -> list[tuple[str, list[float]]]:
    """(the line with its numbers as {}, the numbers) of every figure line."""
    lines = [line.strip() for line in output.splitlines() if match.search(line)]
    return [(NUMBER.sub("{}", line.replace("{", "{{").replace("}", "}}")),
             [float(n) for n in NUMBER.findall(line)]) for line in lines]


def shape(template: str) -> str:
    """A figure line's words: a wider number moves the columns, not the line."""
    return " ".join(template.split())


def run(command: list[str], cwd: Path, pythonpath: Path | None) -> str:
    env = dict(os.environ)
    if pythonpath is not None:
        env["PYTHONPATH"] = os.pathsep.join(filter(None, (str(pythonpath),
                                                          env.get("PYTHONPATH"))))
    result = subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True)
    if result.returncode != 0:
        sys.exit(f"ab: {' '.join(command)} failed in {cwd} ({result.returncode}):\n"
                 f"{result.stdout[-2000:]}{result.stderr[-2000:]}")
    return result.stdout


def compared(template: str, base: list[list[float]], new: list[list[float]]) -> str:
    parts = []
    for column in range(len(base[0])):
        values = {r[column] for r in base} | {r[column] for r in new}
        if len(values) == 1:   # a setting (a speed, a count), not a measurement
            parts.append(f"{values.pop():g}")
            continue
        b = statistics.median(r[column] for r in base)
        n = statistics.median(r[column] for r in new)
        ratio = f" ({n / b:.2f}x)" if b else ""
        lowest = f" [lowest {min(r[column] for r in base):g} -> {min(r[column] for r in new):g}]"
        parts.append(f"{b:g} -> {n:g}{ratio}{lowest}")
    return template.format(*parts)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("base", help="the revision to compare against (git rev)")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--match", default=r"p50|real time|x\b",
                        help="regular expression of the figure lines")
    parser.epilog = "-- COMMAND ...: the benchmark command, run from each tree's root"
    argv = sys.argv[1:]
    split = argv.index("--") if "--" in argv else len(argv)
    args, command = parser.parse_args(argv[:split]), argv[split + 1:]
    if not command:
        parser.error("no command after --")
    match = re.compile(args.match)
    tree, package_dir = base_tree(args.base)
    runs: dict[str, list[list[tuple[str, list[float]]]]] = {"base": [], "new": []}
    for round_ in range(1, args.rounds + 1):
        runs["base"].append(figures(run(command, tree, package_dir), match))
        runs["new"].append(figures(run(command, ROOT, None), match))
        print(f"round {round_} of {args.rounds} done", file=sys.stderr, flush=True)
    templates = [t for t, _ in runs["base"][0]]
    shapes = [shape(t) for t in templates]
    for label, rounds in runs.items():
        if any([shape(t) for t, _ in r] != shapes for r in rounds):
            sys.exit(f"ab: the {label} runs print other figure lines than the first base run")
    print(f"{args.base} -> this tree, medians of {args.rounds} alternated rounds "
          f"(command: {' '.join(command)}):")
    for i, template in enumerate(templates):
        print("  " + compared(template, [r[i][1] for r in runs["base"]],
                              [r[i][1] for r in runs["new"]]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
