"""One campaign case on one worker: the lockstep runner per recorded mode, one flat row.

The row holds the case's inputs, every figure of :class:`~fwid.offline.metrics.RunMetrics` per
mode (``active_max_true_ltr``, ...; ``mode_time`` as one column per supervisor mode, the FMVSS 126
score as JSON), the verdict (the controlled run's when it ran), the command that reproduces the
case, and ``status`` ``ok``; a case that raises is a row with ``status`` ``error`` and the
traceback (the campaign goes on).
"""

from __future__ import annotations

import dataclasses
import json
import os
import socket
import time
import traceback
from collections.abc import Callable

from fwid.offline.campaign.sampling import CampaignCase
from fwid.offline.campaign.spec import Campaign, Mode
from fwid.offline.lockstep import RunSpec
from fwid.offline.metrics import RunMetrics
from fwid.offline.runner import run_one
from fwid.plant_emulator.settings import Mismatch

MISMATCH_KEYS = frozenset(f.name for f in dataclasses.fields(Mismatch))
Row = dict[str, object]


def run_spec(c: CampaignCase, mode: str) -> RunSpec:
    mismatch = Mismatch(**{k: v for k, v in c.parameters.items() if k in MISMATCH_KEYS})
    extra = {k: v for k, v in c.parameters.items() if k not in MISMATCH_KEYS}
    return RunSpec(c.manoeuvre, mode, c.speed_kph, c.direction, c.plant_seed, mismatch, **extra)


def metric_columns(mode: str, metrics: RunMetrics, summary: dict | None) -> Row:
    row: Row = {}
    for name, value in metrics.as_dict().items():
        if name == "mode_time":
            row.update({f"{mode}_time_{k}": v for k, v in value.items()})
        elif name == "fmvss126":
            row[f"{mode}_fmvss126"] = json.dumps(value) if value is not None else None
        else:
            row[f"{mode}_{name}"] = value
    if summary is not None:
        row.update({f"{mode}_plant_{k}": v for k, v in summary.items()})
    return row


def input_columns(c: CampaignCase, command: str) -> Row:
    return {"case_id": c.case_id, "manoeuvre": c.manoeuvre, "speed_kph": c.speed_kph,
            "direction": c.direction, "plant_seed": c.plant_seed, **c.parameters,
            "command": command}


def run_case(campaign: Campaign, c: CampaignCase, command: str) -> Row:
    """The case's row; never raises for what the case does."""
    row = input_columns(c, command)
    started = time.perf_counter()
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    try:
        for mode in campaign.record.modes:
            result, _, metrics = run_one(run_spec(c, mode.value))
            summary = dict(result.plant_summary) if campaign.record.summary else None
            row.update(metric_columns(mode.value, metrics, summary))
        verdict_mode = Mode.ACTIVE if Mode.ACTIVE in campaign.record.modes else Mode.PASSIVE
        row.update(status="ok", verdict=row[f"{verdict_mode.value}_verdict"], error=None)
    except Exception:   # recorded, the campaign goes on
        row.update(status="error", verdict="error", error=traceback.format_exc())
    row["wall_time_s"] = time.perf_counter() - started
    return row


Runner = Callable[[Campaign, CampaignCase, str], Row]
