"""HIL-like traffic made with the contract's encoder (valid CRCs and counters), for tests and
the benchmark: every DBC message at its cycle time with smoothly varying in-range values."""

from __future__ import annotations

import math
from collections.abc import Iterator

from fwid.config.keys import published_signers
from fwid.dbc.contract import Contract, FrameEncoder
from fwid.diagnostics.frames import Frame


def values_at(contract: Contract, name: str, t: float) -> dict[str, float]:
    """SI values for every data signal of ``name``: a slow sine inside 80 % of the range."""
    spec = contract.messages[name]
    values = {}
    for k, signal in enumerate(spec.data_signals):
        middle = 0.5 * (signal.minimum + signal.maximum)
        half = 0.4 * (signal.maximum - signal.minimum)
        dbc_value = middle + half * math.sin(0.7 * t + k)
        if signal.choices or signal.maximum - signal.minimum <= 15:
            dbc_value = round(dbc_value)
        values[signal.name] = dbc_value * signal.si_factor
    return values


def hil_frames(contract: Contract, duration: float, start: float = 1_700_000_000.0,
               channel: str = "vcan0", names: list[str] | None = None) -> Iterator[Frame]:
    """Frames of every (or the named) message at its DBC cycle for ``duration`` s, in time
    order; messages are staggered by 0.1 ms each, as a real bus serialises them."""
    encoder = FrameEncoder(contract, published_signers())
    specs = [contract.messages[n] for n in names] if names else list(contract.messages.values())
    events = []
    for index, spec in enumerate(specs):
        steps = round(duration / spec.cycle_time)
        events.extend((k * spec.cycle_time + index * 1e-4, spec.name) for k in range(steps))
    events.sort()
    for t, name in events:
        frame_id, payload = encoder.encode(name, values_at(contract, name, t))
        yield Frame(start + t, channel, frame_id, payload, is_fd=len(payload) > 8)
