"""Every test process: the plant's 0.3 g reference angles are cached in memory only, never
in the user's cache file (processes the tests start, e.g. fwid-plant, keep the file); the
vehicle of config/vehicle.yaml, shared by the core's and the plant's tests."""

import pytest

from fwid.config.vehicle import VehicleConfig, load_vehicle
from fwid.plant_emulator.reference import ReferenceAngleCache, set_default_cache

set_default_cache(ReferenceAngleCache(path=None))


@pytest.fixture(scope="session")
def vehicle() -> VehicleConfig:
    return load_vehicle()
