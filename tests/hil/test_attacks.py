"""Attacks with bus write access against contract version 2, with real processes on vcan0.

The attacker (:mod:`fwid.rig.attacker`, and can-utils' cansend) knows the DBC and sniffs the
bus but has no key. Each attack must be refused, counted where the README says, and change
nothing the car does. Counts are read three ways: the plant's summary (its verdicts and motor
guard), the status frames on the bus (MOTOR_GUARD, CTRL_SECURITY, CTRL_STATUS) and fwid-diag's
decoder with the keys, independently of both nodes.
"""

from __future__ import annotations

import itertools
import json
import time
from collections import Counter
from pathlib import Path
from types import SimpleNamespace

import can
import pytest

from fwid.config.keys import published_key_ring
from fwid.config.vehicle import load_vehicle
from fwid.daemon.health import SystemState
from fwid.dbc.contract import Contract, FrameChecker, Verdict
from fwid.dbc.enums import GuardState
from fwid.diagnostics.decode import FastDecoder
from fwid.offline.metrics import compute_metrics
from fwid.offline.trace import BusTrace
from fwid.plant_emulator.manoeuvres import load_manoeuvre
from fwid.plant_emulator.settings import load_plant_settings
from fwid.rig.processes import Process, Rig, read_candump_log, wait_for_line
from fwid.rig.tool_shell import ToolShell

from .conftest import CHANNEL

CONTRACT = Contract()
COMMAND_ID = CONTRACT.messages["MOTOR_TORQUE_CMD"].frame_id
REPLAY_AGES = (1, 2, 5, 15, 16, 17, 100, 1000)
ATTACKER_TIMEOUT = 180.0
# Straight line at 60 km/h for as long as the test needs (the shipped one ends after 60 s).
STRAIGHT = """kind: straight_line
description: Straight line, speed held, long
entry_speed_kph: 60.0
settle_time: 1.0
throttle: hold
run_time: 600.0
"""
FORGED_TORQUE = {f"TORQUE_CMD_{w}": t for w, t in
                 zip(("FL", "FR", "RL", "RR"), (1000, -1000, 1000, -1000), strict=True)}


def long_straight(tmp_path: Path) -> str:
    path = tmp_path / "long_straight.yaml"
    path.write_text(STRAIGHT)
    return str(path)


def start(rig: Rig, tmp_path: Path, *plant_args: str,
          attackers: tuple[tuple[str, ...], ...] = ()) -> SimpleNamespace:
    """Attackers (each an argv of rig.attacker, with --after) and a tool shell first, then
    candump, daemon and plant: a Python process or a fork started during the run stalls the
    user-mode Linux guest for longer than an input timeout. So does one that exits: the
    attackers stay when their attack is over, and everything ends after the daemon."""
    spies = [rig.attacker(*argv, "--stay") for argv in attackers]
    for spy in spies:
        assert wait_for_line(spy, "attacker: ", ATTACKER_TIMEOUT), spy.output()
    tools = ToolShell()
    log = tmp_path / "bus.log"
    recorder = rig.candump(log)
    daemon = rig.daemon()
    assert wait_for_line(daemon, f"bus {CHANNEL} open", 60), daemon.output()
    summary = tmp_path / "plant_summary.json"
    plant = rig.plant("--summary", str(summary), *plant_args)
    assert wait_for_line(daemon, "inputs valid", 60), daemon.output() + plant.output()
    return SimpleNamespace(rig=rig, daemon=daemon, plant=plant, recorder=recorder, log=log,
                           summary=summary, spies=spies, tools=tools)


def finish(run: SimpleNamespace) -> tuple[list[can.Message], dict]:
    """Stop everything; the recording and the plant's summary."""
    for process in (run.daemon, run.plant):
        code, _ = process.stop()
        assert code == 0, process.output()
    run.tools.close()
    for spy in run.spies:
        spy.stop()
    time.sleep(0.2)
    run.recorder.stop()
    return read_candump_log(run.log), json.loads(run.summary.read_text())


def recorded_so_far(run: SimpleNamespace) -> list[can.Message]:
    """What candump has recorded up to now (it spools to tmpfs until it is stopped)."""
    spool = run.recorder.spool
    return read_candump_log(spool if spool is not None else run.log)


def sent_by(process: Process) -> int:
    """Wait for a pre-started attacker to end its attack; the number of frames it sent."""
    if not wait_for_line(process, "attacker: sent", ATTACKER_TIMEOUT):
        pytest.fail(f"attacker did not finish in {ATTACKER_TIMEOUT} s:\n{process.output()}")
    line = next(x for x in process.output().splitlines() if x.startswith("attacker: sent"))
    return int(line.split()[2])


def status_values(frames: list[can.Message], name: str) -> list[dict[str, float]]:
    checker = FrameChecker(CONTRACT)
    spec = CONTRACT.messages[name]
    return [checker.check(f.arbitration_id, bytes(f.data)).signals for f in frames
            if f.arbitration_id == spec.frame_id]


def diag_decoded(frames: list[can.Message], frame_id: int) -> list[tuple[float, Verdict]]:
    """fwid-diag's decoder with the keys: (receive time, verdict) of every frame on
    ``frame_id``."""
    decoder = FastDecoder(CONTRACT, published_key_ring().keys)
    return [(f.timestamp, decoder.decode(f.arbitration_id, bytes(f.data), False, "", f.is_fd,
                                         f.timestamp).verdict)
            for f in frames if f.arbitration_id == frame_id]


def genuine_command_times(frames: list[can.Message]) -> list[float]:
    """Receive times of the commands fwid-diag's decoder finds usable."""
    return [t for t, verdict in diag_decoded(frames, COMMAND_ID) if verdict.usable]


def guard_while_commanded(frames: list[can.Message], commands: list[float]
                          ) -> list[dict[str, float]]:
    """MOTOR_GUARD between the first and the last of ``commands``: once the daemon has
    stopped (it stops before the plant), the plant's command timeout is right."""
    return status_values([f for f in frames if commands[0] <= f.timestamp <= commands[-1]],
                         "MOTOR_GUARD")


def diag_verdicts(frames: list[can.Message], frame_id: int) -> Counter[str]:
    """fwid-diag's decoder with the keys: the verdicts of every frame on ``frame_id``."""
    return Counter(verdict.value for _, verdict in diag_decoded(frames, frame_id))


def test_forged_and_replayed_commands_are_refused_counted_and_never_reach_the_motors(
        rig, tmp_path):
    # forged: valid CRC, alive counter and freshness one ahead, the sniffed MAC, +-1000 N m;
    # one in ten cycles (below the lockout rate), 15 s after the daemon's first command (the
    # plant is up by then); verbatim replays 1 .. 1000 cycles old from about 20 s on
    spoof = ("spoof", "--message", "MOTOR_TORQUE_CMD", "--every", "10", "--after", "1500",
             "--duration", "3", *[f"--set={k}={v}" for k, v in FORGED_TORQUE.items()])
    replay = ("replay", "--message", "MOTOR_TORQUE_CMD", "--after", "1000",
              "--ages", ",".join(map(str, REPLAY_AGES)), "--duration", "60")
    run = start(rig, tmp_path, "--manoeuvre", long_straight(tmp_path),
                attackers=(spoof, replay))
    forged = sent_by(run.spies[0])
    # the same forgery once more from can-utils' cansend (an outside tool, CAN FD syntax)
    genuine = bytes(next(f for f in reversed(recorded_so_far(run))
                         if f.arbitration_id == COMMAND_ID).data)
    forged_hex = bytearray(genuine)
    forged_hex[-1] ^= 0x5A
    run.tools.run(f"cansend {CHANNEL} {COMMAND_ID:03X}##1{forged_hex.hex().upper()}")
    replayed = sent_by(run.spies[1])
    time.sleep(0.5)
    frames, summary = finish(run)
    assert forged >= 10 and replayed == len(REPLAY_AGES)
    verdicts = summary["command_verdicts"]
    assert verdicts.get("bad_mac") == forged + 1, verdicts
    assert verdicts.get("stale_freshness") == replayed, json.dumps(verdicts)
    # every refusal by authentication counts toward the lockout (a counter jump of the genuine
    # sender after a stall of the plant too)
    refusals = sum(verdicts.get(v, 0) for v in ("bad_mac", "stale_freshness", "counter_jump"))
    assert summary["motor_guard"]["auth_failures"] == refusals
    assert summary["motor_guard"]["lockouts"] == 0
    # independently: fwid-diag with the keys sees the same refusals on the recording
    seen = diag_verdicts(frames, COMMAND_ID)
    assert seen["bad_mac"] == forged + 1 and seen["stale_freshness"] == replayed, seen
    # the motors never followed: torque feedback stays with the straight-line commands
    trace = BusTrace(frames, CONTRACT)
    feedback = [abs(trace.signal("MOTOR_TORQUE_FB", f"TORQUE_FB_{w}")).max()
                for w in ("FL", "FR", "RL", "RR")]
    assert max(feedback) < 300.0, feedback
    guard = status_values(frames, "MOTOR_GUARD")
    assert guard[-1]["AUTH_FAIL_COUNT"] == refusals
    # While the daemon commands (after it stops a timeout is right): no lockout, and a command
    # timeout only where the genuine commands paused for longer than the timeout. A stalled
    # guest pauses them for candump as for the plant; a plant that left them unread in its
    # socket (it did, when it ran late) timed out while they kept coming.
    genuine = genuine_command_times(frames)
    states = guard_while_commanded(frames, genuine)[20:]
    assert GuardState.LOCKOUT not in {g["GUARD_STATE"] for g in states}
    timeouts = states[-1]["CMD_TIMEOUT_COUNT"] - states[0]["CMD_TIMEOUT_COUNT"]
    timeout = load_plant_settings().command_timeout
    pauses = [(round(a - genuine[0], 2), round(b - a, 3)) for a, b in itertools.pairwise(genuine)
              if b - a > timeout]
    assert timeouts <= len(pauses), (timeouts, pauses)


def test_forged_driver_frames_are_refused_and_the_input_stays_valid(rig, tmp_path):
    # one counter ahead after every genuine DRIVER frame for 3 s: full throttle, controller off
    spoof = ("spoof", "--message", "DRIVER", "--after", "500", "--duration", "3",
             "--set=ACCEL_PEDAL=100", "--set=CTRL_ENABLE_REQ=0")
    run = start(rig, tmp_path, "--manoeuvre", long_straight(tmp_path), attackers=(spoof,))
    forged = sent_by(run.spies[0])
    time.sleep(0.3)
    frames, _ = finish(run)
    assert forged >= 150
    security = status_values(frames, "CTRL_SECURITY")
    assert security[-1]["BAD_MAC_COUNT"] == forged
    assert any(s["FAULT_AUTH"] for s in security)
    status = status_values(frames, "CTRL_STATUS")
    # from the first ACTIVE frame on the daemon never left ACTIVE, FAULT_DRIVER never set
    first = next(i for i, s in enumerate(status) if s["SYSTEM_STATE"] == SystemState.ACTIVE)
    other = [(i, sorted(k for k, v in s.items() if k.startswith("FAULT_") and v))
             for i, s in enumerate(status[first:-30]) if s["SYSTEM_STATE"] != SystemState.ACTIVE]
    assert not other, (len(status) - first, other[:5], other[-5:])
    assert not any(s["FAULT_DRIVER"] for s in status[first:])
    commands = status_values(frames, "MOTOR_TORQUE_CMD")
    assert max(abs(c[f"TORQUE_CMD_{w}"]) for c in commands for w in ("FL", "RR")) < 300.0
    assert diag_verdicts(frames, CONTRACT.messages["DRIVER"].frame_id)["bad_mac"] == forged


def test_a_restart_of_each_side_resynchronises_and_old_frames_stay_refused(rig, tmp_path):
    run = start(rig, tmp_path, "--manoeuvre", long_straight(tmp_path))
    time.sleep(1.0)
    before = recorded_so_far(run)
    old_commands = [bytes(f.data) for f in before if f.arbitration_id == COMMAND_ID][-3:]
    # the daemon restarts (SIGTERM, start again: its freshness bound persists in the rig)
    code, _ = run.daemon.stop()
    assert code == 0
    run.daemon = rig.daemon()
    assert wait_for_line(run.daemon, "inputs valid", 60), run.daemon.output()
    time.sleep(1.0)
    # old command frames from before the restart, sent with cansend, are stale
    for data in old_commands:
        run.tools.run(f"cansend {CHANNEL} {COMMAND_ID:03X}##1{data.hex().upper()}")
    # the plant restarts: the daemon resynchronises its inputs and is ACTIVE again
    code, _ = run.plant.stop()
    assert code == 0
    first_summary = json.loads(run.summary.read_text())
    run.plant = rig.plant("--summary", str(run.summary), "--manoeuvre",
                          long_straight(tmp_path))
    assert wait_for_line(run.plant, "Created a socket", 60), run.plant.output()
    settled = time.time() + 2.0
    time.sleep(4.0)
    ended = time.time()              # before finish() stops the daemon, then the plant
    frames, summary = finish(run)
    # each old frame is on the bus twice (genuine, then the copy); an independent receiver
    # (fwid-diag's decoder with the keys) and the plant both refuse every copy as stale
    copies = [i for i, f in enumerate(frames) if bytes(f.data) in old_commands]
    assert len(copies) == 2 * len(old_commands)
    decoder = FastDecoder(CONTRACT, published_key_ring().keys)
    verdicts = [decoder.decode(f.arbitration_id, bytes(f.data), False, "", f.is_fd,
                               f.timestamp).verdict.value
                for f in frames if f.arbitration_id == COMMAND_ID]
    command_indices = [i for i, f in enumerate(frames) if f.arbitration_id == COMMAND_ID]
    copy_verdicts = [verdicts[command_indices.index(i)] for i in copies[len(old_commands):]]
    assert copy_verdicts == ["stale_freshness"] * len(old_commands), copy_verdicts
    assert first_summary["command_verdicts"].get("stale_freshness") == len(old_commands), \
        json.dumps(first_summary["command_verdicts"])
    # freshness values of both directions only ever grow, across both restarts
    for name in ("MOTOR_TORQUE_CMD", "IMU"):
        spec = CONTRACT.messages[name]
        values = [int.from_bytes(bytes(f.data)[8:16], "little") for f in frames
                  if f.arbitration_id == spec.frame_id and f.is_fd]
        genuine = [v for v in values if v not in {
            int.from_bytes(d[8:16], "little") for d in old_commands}]
        assert all(b > a for a, b in itertools.pairwise(genuine)), name
    # from 2 s after the plant's restart until the end: ACTIVE, and the motors obey
    late = [f for f in frames if settled <= f.timestamp <= ended]
    assert {s["SYSTEM_STATE"] for s in status_values(late, "CTRL_STATUS")} == \
        {SystemState.ACTIVE}
    assert {g["GUARD_STATE"] for g in status_values(late, "MOTOR_GUARD")} == \
        {GuardState.NORMAL}
    assert summary["command_verdicts"].get("ok", 0) > 200


def test_a_flood_of_forged_commands_locks_the_motors_out_then_they_recover(rig, tmp_path):
    spoof = ("spoof", "--message", "MOTOR_TORQUE_CMD", "--after", "1500", "--duration", "1",
             *[f"--set={k}={v}" for k, v in FORGED_TORQUE.items()])
    run = start(rig, tmp_path, "--manoeuvre", long_straight(tmp_path), attackers=(spoof,))
    forged = sent_by(run.spies[0])
    time.sleep(3.0)        # the lockout hold is 2 s after the last failure
    frames, summary = finish(run)
    assert forged >= 50
    assert summary["motor_guard"]["lockouts"] == 1
    states = [g["GUARD_STATE"] for g in
              guard_while_commanded(frames, genuine_command_times(frames))]
    assert GuardState.LOCKOUT in states
    assert states[-5:] == [GuardState.NORMAL] * 5          # recovered by itself
    trace = BusTrace(frames, CONTRACT)
    assert max(abs(trace.signal("MOTOR_TORQUE_FB", "TORQUE_FB_FL"))) < 300.0


def test_the_65_kph_fishhook_passes_with_spoofers_on_the_bus(rig, tmp_path):
    """Forged commands (one in ten cycles) and forged DRIVER frames (every cycle) during the
    paper's manoeuvre: the controlled car passes as without them."""
    log = tmp_path / "bus.log"
    recorder = rig.candump(log)
    daemon = rig.daemon()
    assert wait_for_line(daemon, f"bus {CHANNEL} open", 60), daemon.output()
    summary_path = tmp_path / "plant_summary.json"
    spoof_commands = rig.attacker("spoof", "--message", "MOTOR_TORQUE_CMD", "--every", "10",
                                  "--duration", "40",
                                  *[f"--set={k}={v}" for k, v in FORGED_TORQUE.items()])
    spoof_driver = rig.attacker("spoof", "--message", "DRIVER", "--duration", "40",
                                "--set=ACCEL_PEDAL=100", "--set=CTRL_ENABLE_REQ=0")
    plant = rig.plant("--manoeuvre", "fishhook", "--speed-kph", "65", "--direction", "left",
                      "--summary", str(summary_path))
    plant.popen.wait(90)
    for attacker in (spoof_commands, spoof_driver):
        attacker.stop()
    daemon.stop()
    time.sleep(0.2)
    recorder.stop()
    frames = read_candump_log(log)
    summary = json.loads(summary_path.read_text())
    metrics = compute_metrics(BusTrace(frames, CONTRACT), summary, load_vehicle(),
                              load_manoeuvre("fishhook").spec.kind)
    refused = summary["command_verdicts"].get("bad_mac", 0)
    security = status_values(frames, "CTRL_SECURITY")
    print(f"\nfishhook 65 km/h with spoofers: verdict {metrics.verdict}, max LTR "
          f"{metrics.max_true_ltr:.3f}; forged commands refused {refused}, forged inputs "
          f"refused {security[-1]['BAD_MAC_COUNT']:.0f}, failsafe {metrics.failsafe_time} s")
    assert refused >= 50 and security[-1]["BAD_MAC_COUNT"] >= 500
    assert summary["motor_guard"]["lockouts"] == 0
    assert metrics.verdict == "pass", metrics
    assert metrics.failsafe_time == 0.0
    assert not summary["two_wheel_lift"]


@pytest.fixture(autouse=True)
def _no_stray_attackers(rig):
    yield
    rig.stop_all()
