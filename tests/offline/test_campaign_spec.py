"""Campaign files: validation (one line, exit 78) and reproducible sampling (issue 15)."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from dataclasses import replace

import numpy as np
import pytest

from fwid.config.loader import EX_CONFIG, ConfigError
from fwid.offline.campaign import sampling
from fwid.offline.campaign.spec import CAMPAIGN_DIR, load_campaign

BASE = """\
name: t
seed: 42
samples: 3
manoeuvres:
  - name: fishhook
    speeds_kph: [50.0, 60.0]
  - name: iso3888_2
directions: [left, right]
parameters:
  friction_scale: {dist: grid, values: [1.0, 0.8, 0.5]}
  mass_scale: {dist: uniform, low: 0.9, high: 1.2}
  cg_height_offset: {dist: normal, mean: 0.0, std: 0.2, low: -0.05, high: 0.1}
  motor_lag_scale: {dist: fixed, value: 2.0}
"""


def write(tmp_path, text: str, name: str = "c.yaml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


@pytest.fixture
def campaign(tmp_path):
    return load_campaign(write(tmp_path, BASE))


def test_shipped_campaigns_load():
    files = sorted(CAMPAIGN_DIR.glob("*.yaml"))
    assert files
    for path in files:
        assert load_campaign(path).case_count() > 0


def test_case_count_and_nesting(campaign):
    # (2 fishhook speeds + iso's file speed) x 2 directions x 3 grid values x 3 samples
    assert campaign.case_count() == 3 * 2 * 3 * 3
    cases = sampling.cases(campaign)
    assert [c.case_id for c in cases] == list(range(54))
    assert (cases[0].manoeuvre, cases[0].speed_kph, cases[0].direction) == \
        ("fishhook", 50.0, "left")
    assert cases[-1].manoeuvre == "iso3888_2" and cases[-1].speed_kph is None
    # every grid value, samples times, for each run and direction
    for start in range(0, 54, 9):
        block = cases[start:start + 9]
        assert sorted(c.parameters["friction_scale"] for c in block) == [0.5] * 3 + [0.8] * 3 + \
            [1.0] * 3
        assert len({(c.manoeuvre, c.speed_kph, c.direction) for c in block}) == 1


def test_same_seed_same_cases_and_another_seed_others(tmp_path, campaign):
    again = load_campaign(write(tmp_path, BASE, "again.yaml"))
    assert sampling.cases(again) == sampling.cases(campaign)
    other = sampling.cases(replace(campaign, seed=43))
    assert all(a.parameters["mass_scale"] != b.parameters["mass_scale"]
               for a, b in zip(other, sampling.cases(campaign), strict=True))
    assert len({c.plant_seed for c in sampling.cases(campaign)}) == 54


def test_a_case_is_the_spawned_child_of_its_id_alone(campaign):
    """Case i draws from SeedSequence(seed).spawn(N)[i], derived without the others, in the
    file's order (uniform mass first, then the bounded normal by redrawing)."""
    children = np.random.SeedSequence(42).spawn(campaign.case_count())
    for case_id in (53, 0, 17):
        rng = np.random.Generator(np.random.PCG64(children[case_id]))
        mass = rng.uniform(0.9, 1.2)
        cg = rng.normal(0.0, 0.2)
        while not -0.05 <= cg <= 0.1:
            cg = rng.normal(0.0, 0.2)
        c = sampling.case(campaign, case_id)
        assert c.parameters == {"friction_scale": c.parameters["friction_scale"],
                                "mass_scale": mass, "cg_height_offset": cg,
                                "motor_lag_scale": 2.0}
        assert c.plant_seed == int(children[case_id].generate_state(1, np.uint32)[0])


def test_the_draws_are_pinned(campaign):
    """The same numbers on any machine: PCG64 and SeedSequence are specified bit for bit."""
    assert sampling.case(campaign, 5).parameters["mass_scale"] == pytest.approx(
        0.9759061656, abs=1e-9)


def test_a_case_id_out_of_range_is_refused(campaign):
    with pytest.raises(ValueError, match=r"cases 0\.\.53"):
        sampling.case(campaign, 54)


@pytest.mark.parametrize(("change", "message"), [
    (("samples: 3", "samples: 0"), "samples: 0 is below the minimum 1"),
    (("seed: 42", "seed: -1"), "seed: -1 is below the minimum 0"),
    (("directions: [left, right]", "directions: [left, up]"), "directions: expected left"),
    (("name: fishhook", "name: fishhok"), "manoeuvres[0].name: no manoeuvre 'fishhok'"),
    (("speeds_kph: [50.0, 60.0]", "speeds_kph: [50.0, 260.0]"),
     "manoeuvres[0].speeds_kph[1]: 260.0 is above the maximum 200.0"),
    (("mass_scale:", "mass_scal:"), "parameters.mass_scal: not a parameter"),
    (("dist: uniform", "dist: gauss"), "parameters.mass_scale.dist: expected one of"),
    (("low: 0.9, high: 1.2", "low: 0.9"), "parameters.mass_scale.high: missing key"),
    (("low: 0.9, high: 1.2", "low: 0.9, high: 1.2, std: 1.0"),
     "parameters.mass_scale.std: not a key of dist uniform"),
    (("low: 0.9, high: 1.2", "low: 1.2, high: 0.9"),
     "parameters.mass_scale.low: 1.2 is not below high 0.9"),
    (("low: 0.9, high: 1.2", "low: 0.9, high: 2.5"),
     "parameters.mass_scale: 0.9..2.5 leaves the parameter's bounds 0.5..2"),
    (("mean: 0.0, std: 0.2", "mean: 0.3, std: 0.2"), "cg_height_offset.mean: 0.3 is outside"),
    (("std: 0.2", "std: -0.2"), "cg_height_offset.std: -0.2 is below the minimum 0.0"),
    (("values: [1.0, 0.8, 0.5]", "values: []"), "friction_scale.values: expected at least one"),
    (("samples: 3", "samples: 3\nsample: 4"), "sample: unknown key"),
    (("seed: 42", "seed: 1:30"), "seed: expected an integer, got '1:30'"),
    (("motor_lag_scale: {dist: fixed, value: 2.0}",
      "tick_jitter: {dist: uniform, low: 0.0, high: 0.0085}"),
     "parameters.tick_delay + tick_jitter: up to 0.0095 s, past the latest tick 0.009 s"),
    (("motor_lag_scale: {dist: fixed, value: 2.0}", "frame_loss: {dist: fixed, value: 0.6}"),
     "parameters.frame_loss: 0.6..0.6 leaves the parameter's bounds 0..0.5"),
    (("motor_lag_scale: {dist: fixed, value: 2.0}",
      "frame_latency: {dist: uniform, low: 0.0, high: 0.012}"),
     "parameters.frame_latency: 0..0.012 leaves the parameter's bounds 0..0.009"),
])
def test_a_wrong_file_is_one_line_naming_the_key(tmp_path, change, message):
    path = write(tmp_path, BASE.replace(*change))
    with pytest.raises(ConfigError) as error:
        load_campaign(path)
    assert str(error.value).startswith(f"{path}: ")
    assert message in str(error.value)
    assert "\n" not in str(error.value)


def test_the_command_exits_78_with_one_line(tmp_path):
    path = write(tmp_path, BASE.replace("samples: 3", "samples: many"))
    done = subprocess.run([sys.executable, "-m", "fwid.offline.cli", "campaign", str(path)],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == EX_CONFIG
    assert done.stderr.splitlines() == [
        f"config error: {path}: samples: expected an integer, got 'many'"]
    assert done.stdout == ""


def test_a_cases_bus_knobs_reach_its_run_and_its_mismatch_knobs_the_plant():
    from fwid.offline.campaign.case import run_spec
    from fwid.offline.campaign.sampling import CampaignCase

    case = CampaignCase(7, "step_steer", 80.0, "right",
                        {"frame_latency": 0.004, "tick_jitter": 0.002, "mass_scale": 1.1}, 99)
    spec = run_spec(case, "active")
    assert (spec.frame_latency, spec.tick_jitter, spec.mismatch.mass_scale) == (0.004, 0.002, 1.1)
    assert (spec.seed, spec.direction, spec.entry_speed_kph) == (99, "right", 80.0)
