"""The with-vcan harness tests run on the host, never inside with-vcan's own UML guest.

User-mode Linux cannot run inside user-mode Linux (the inner kernel boots but cannot start its
init), and these tests boot UML themselves, so `scripts/test` runs them in a pytest session of
their own on the host before the main session inside `scripts/with-vcan`. In a session where
they cannot run or already ran they are deselected, counted in pytest's summary and named in
one line at its end: never skipped silently.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
_NOTE = pytest.StashKey[tuple[int, str]]()


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers", "harness: tests of scripts/with-vcan itself; run on the host (scripts/test)")


def _why_not_here() -> str | None:
    if os.environ.get("FWID_HARNESS_RAN") == "host":
        return "scripts/test ran them on the host before this session"
    if os.environ.get("FWID_VCAN_INSIDE") == "uml":
        return "this session runs inside with-vcan's UML guest, and UML cannot nest"
    return None


def _mine(item: pytest.Item) -> bool:
    return HERE in Path(item.path).resolve().parents


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    mine = [item for item in items if _mine(item)]
    for item in mine:
        item.add_marker(pytest.mark.harness)
        # one pytest-xdist worker runs them all, one after the other: each boots a UML guest
        # pinned to a CPU it chooses by the guests already running (scripts/test, -n auto)
        item.add_marker(pytest.mark.xdist_group("uml-guests"))
    why = _why_not_here()
    if not mine or why is None:
        return
    config.hook.pytest_deselected(items=mine)
    items[:] = [item for item in items if not _mine(item)]
    config.stash[_NOTE] = (len(mine), why)


def pytest_terminal_summary(terminalreporter, exitstatus: int, config: pytest.Config) -> None:
    note = config.stash.get(_NOTE, None)
    if note is not None:
        count, why = note
        terminalreporter.write_line(
            f"with-vcan harness: {count} tests deselected here: {why} "
            "(on the host: .venv/bin/python -m pytest tests/harness)")
