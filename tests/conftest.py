"""Every test process: the plant's 0.3 g reference angles are cached in memory only, never
in the user's cache file (processes the tests start, e.g. fwid-plant, keep the file)."""

from fwid.plant_emulator.reference import ReferenceAngleCache, set_default_cache

set_default_cache(ReferenceAngleCache(path=None))
