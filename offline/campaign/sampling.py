"""A campaign's cases, each derived from the campaign and its id alone.

Case ids run 0 .. N-1 over manoeuvre x entry speed x direction x grid point x sample, in that
nesting (the file's order; the last grid parameter varies fastest). The random parameters of case
``i`` come from numpy's ``Generator(PCG64(SeedSequence(seed, spawn_key=(i,))))``, which is
``SeedSequence(seed).spawn(N)[i]`` without spawning the others: no shared stream, so the same file
and seed give the same cases on any machine and in any order, and one case is re-derived alone.
Parameters are drawn in the file's order; ``normal`` redraws until the value is in ``low..high``.
The plant's own noise seed is the case's SeedSequence state, not a draw, so adding a parameter
does not change it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fwid.offline.campaign.spec import Campaign, Distribution, Kind

MAX_REDRAWS = 10_000


@dataclass(frozen=True)
class CampaignCase:
    case_id: int
    manoeuvre: str
    speed_kph: float | None          # None: the manoeuvre file's entry speed
    direction: str
    parameters: dict[str, float]     # every parameter of the file, by name
    plant_seed: int


def _rng(seed: int, case_id: int) -> tuple[np.random.Generator, int]:
    sequence = np.random.SeedSequence(seed, spawn_key=(case_id,))
    plant_seed = int(sequence.generate_state(1, np.uint32)[0])
    return np.random.Generator(np.random.PCG64(sequence)), plant_seed


def _draw(dist: Distribution, rng: np.random.Generator) -> float:
    if dist.dist is Kind.UNIFORM:
        return float(rng.uniform(dist.low, dist.high))
    if dist.dist is Kind.NORMAL:
        for _ in range(MAX_REDRAWS):
            value = float(rng.normal(dist.mean, dist.std))
            if dist.low <= value <= dist.high:  # type: ignore[operator]
                return value
        raise ValueError(f"normal({dist.mean}, {dist.std}) gave no value in "
                         f"{dist.low}..{dist.high} in {MAX_REDRAWS} draws")
    return float(dist.value)  # type: ignore[arg-type]


def _unravel(index: int, sizes: list[int]) -> list[int]:
    """Mixed-radix digits of ``index``, the last size varying fastest."""
    digits = []
    for size in reversed(sizes):
        index, digit = divmod(index, size)
        digits.append(digit)
    return digits[::-1]


def case(campaign: Campaign, case_id: int) -> CampaignCase:
    """Case ``case_id`` of ``campaign`` (ValueError when out of range)."""
    if not 0 <= case_id < campaign.case_count():
        raise ValueError(f"case {case_id}: the campaign has cases 0..{campaign.case_count() - 1}")
    runs = [(m.name, v) for m in campaign.manoeuvres for v in (m.speeds_kph or (None,))]
    grids = [(name, d.values) for name, d in campaign.parameters.items() if d.dist is Kind.GRID]
    sizes = [len(runs), len(campaign.directions), *(len(v) for _, v in grids), campaign.samples]
    run, direction, *grid_digits, _sample = _unravel(case_id, sizes)
    rng, plant_seed = _rng(campaign.seed, case_id)
    grid_values = {name: float(values[digit])  # type: ignore[index]
                   for (name, values), digit in zip(grids, grid_digits, strict=True)}
    parameters = {name: grid_values[name] if name in grid_values else _draw(dist, rng)
                  for name, dist in campaign.parameters.items()}
    manoeuvre, speed = runs[run]
    return CampaignCase(case_id, manoeuvre, speed, campaign.directions[direction], parameters,
                        plant_seed)


def cases(campaign: Campaign) -> list[CampaignCase]:
    return [case(campaign, i) for i in range(campaign.case_count())]
