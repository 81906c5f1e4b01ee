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


@pytest.fixture(scope="session")
def plant_step_compiled() -> None:
    """The plant's compiled step in this machine's kernel cache before the first plant starts:
    on a cold cache Numba takes about 10 s inside user-mode Linux, and a test that times its
    attacks from the daemon's commands (test_attacks.py) must not find the plant still
    starting. The plant process then loads it (about 3 s in the guest)."""
    from fwid.config.kernels import Kernel
    from fwid.config.vehicle import load_vehicle
    from fwid.plant_emulator.body import Body
    from fwid.plant_emulator.settings import load_plant_settings

    settings = load_plant_settings()
    body = Body(load_vehicle(), settings)
    assert settings.kernel is not Kernel.COMPILED or body.kernel is Kernel.COMPILED, \
        body.kernel_unavailable


@pytest.fixture
def rig(tmp_path: Path, plant_step_compiled: None) -> Iterator[Rig]:
    try:
        require_interface(CHANNEL)
    except RigError as error:
        pytest.fail(str(error), pytrace=False)
    bench = Rig(CHANNEL, tmp_path)
    yield bench
    bench.stop_all()
