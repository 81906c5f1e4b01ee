"""HIL fixtures: a real vcan0 is required; its absence is a failure, never a skip."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest

from fwid.rig.processes import Rig, RigError, require_interface

CHANNEL = os.environ.get("FWID_HIL_CHANNEL", "vcan0")


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    here = Path(__file__).parent
    for item in items:
        if here in Path(item.fspath).parents:
            item.add_marker(pytest.mark.hil)


@pytest.fixture
def rig(tmp_path: Path) -> Iterator[Rig]:
    try:
        require_interface(CHANNEL)
    except RigError as error:
        pytest.fail(str(error), pytrace=False)
    bench = Rig(CHANNEL, tmp_path)
    yield bench
    bench.stop_all()
