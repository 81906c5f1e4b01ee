"""Lockstep bus faults (issue 15's knobs): tick jitter, frame latency and frame loss, seeded
and counted."""

from __future__ import annotations

import collections
import math

import pytest

from fwid.offline.lockstep import Configs, RunSpec, run_lockstep

MOTOR_TORQUE_CMD = 0x100
INPUT_IDS = {0x110, 0x120, 0x130, 0x140, 0x150, 0x160}   # WHEEL_SPEEDS .. DRIVER
SPEC = dict(manoeuvre="straight_braking", mode="active", entry_speed_kph=40.0, seed=5)


@pytest.fixture(scope="module")
def configs() -> Configs:
    return Configs.load()


def command_offsets_ms(result) -> collections.Counter:
    """Where in its 10 ms period each torque command went out, in whole ms."""
    return collections.Counter(round(f.timestamp * 1000) % 10 for f in result.frames
                               if f.arbitration_id == MOTOR_TORQUE_CMD)


def test_without_jitter_every_tick_comes_tick_delay_after_the_burst(configs):
    result = run_lockstep(RunSpec(**SPEC, tick_delay=0.002), configs)
    assert set(command_offsets_ms(result)) == {2}
    assert result.plant_summary["lost_frames"] == 0


def test_jitter_spreads_the_ticks_over_delay_to_delay_plus_jitter(configs):
    offsets = command_offsets_ms(run_lockstep(RunSpec(**SPEC, tick_delay=0.002,
                                                      tick_jitter=0.004), configs))
    assert set(offsets) <= {2, 3, 4, 5, 6}
    ticks = sum(offsets.values())
    for interior in (3, 4, 5):    # uniform on 2..6 ms, rounded to 1 ms steps: 1/4 each
        assert offsets[interior] / ticks == pytest.approx(0.25, abs=0.06)


def test_frame_latency_makes_its_share_of_input_frames_miss_their_tick(configs):
    """Ticks 2 ms after the burst, each input frame 0..4 ms late on the plant's 1 ms steps:
    those rounded to 3 ms or more (U >= 2.5 ms, 3/8 of them) reach the controller after the
    tick of their cycle."""
    result = run_lockstep(RunSpec(**SPEC, tick_delay=0.002, frame_latency=0.004), configs)
    inputs = sum(f.arbitration_id in INPUT_IDS for f in result.frames)
    late = result.plant_summary["frames_after_their_tick"]
    sigma = math.sqrt(inputs * 0.375 * 0.625)
    assert abs(late - 0.375 * inputs) < 4 * sigma
    assert run_lockstep(RunSpec(**SPEC), configs).plant_summary["frames_after_their_tick"] == 0


def test_frame_loss_drops_that_share_of_frames_both_ways(configs):
    clean = run_lockstep(RunSpec(**SPEC), configs)
    lossy = run_lockstep(RunSpec(**SPEC, frame_loss=0.1), configs)
    lost = lossy.plant_summary["lost_frames"]
    offered = len(lossy.frames) + lost
    sigma = math.sqrt(offered * 0.1 * 0.9)
    assert abs(lost - 0.1 * offered) < 4 * sigma
    commands = sum(f.arbitration_id == MOTOR_TORQUE_CMD for f in lossy.frames)
    clean_commands = sum(f.arbitration_id == MOTOR_TORQUE_CMD for f in clean.frames)
    assert 0.8 * clean_commands < commands < 0.97 * clean_commands   # commands are lost too


def test_the_faults_are_a_function_of_the_seed(configs):
    spec = RunSpec(**SPEC, tick_jitter=0.003, frame_loss=0.05)
    first, second = run_lockstep(spec, configs), run_lockstep(spec, configs)
    assert [(f.timestamp, f.arbitration_id) for f in first.frames] == \
        [(f.timestamp, f.arbitration_id) for f in second.frames]


@pytest.mark.parametrize("knobs", [dict(tick_delay=0.006, tick_jitter=0.004),
                                   dict(tick_jitter=-0.001), dict(frame_loss=0.6),
                                   dict(frame_latency=0.0095)])
def test_impossible_bus_faults_are_refused(knobs):
    with pytest.raises(ValueError):
        RunSpec(**SPEC, **knobs)


def test_the_commands_bus_flags_reach_the_run_and_name_it():
    from fwid.offline import cli

    args = cli.build_parser().parse_args(
        ["run", "iso3888_2", "--speed-kph", "52.5", "--frame-latency", "0.004",
         "--tick-jitter", "0.002"])
    case = cli._case(args, ("active",))
    spec = case.spec("active")
    assert (spec.frame_latency, spec.tick_jitter, spec.tick_delay) == (0.004, 0.002,
                                                                        RunSpec.tick_delay)
    assert case.label == "iso3888_2_52.5kph_left_tick_jitter0.002_frame_latency0.004"


def test_an_impossible_bus_flag_is_a_one_line_error_before_any_run(capsys):
    from fwid.offline.cli import main

    assert main(["run", "straight_braking", "--frame-latency", "0.02"]) == 2
    assert capsys.readouterr().err == "fwid-offline: frame_latency must be 0..0.009 s\n"
