"""The unit and networkd files: systemd-analyze verify (warnings are errors), the offline
security score, the directives the daemon depends on, and networkd keys this systemd knows."""

from __future__ import annotations

import json
import re
import shlex
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import cantools
import pytest
import yaml

from fwid.daemon.cli import parse_args
from fwid.dbc import DBC_PATH

REPO = Path(__file__).resolve().parents[2]
SYSTEMD_DIR = REPO / "systemd"
UNIT = SYSTEMD_DIR / "fwid-daemon.service"
INSTALLED_EXEC = "/opt/fwid/venv/bin/fwid-daemon"

# systemd-analyze security --offline=yes, systemd 252. The whole scale runs 0 (PERFECT) to 10
# (UNSAFE); a unit with the obvious hardening only scores ~5.4 (MEDIUM) here. What this unit
# leaves open on purpose (the host's network namespace for can0, SCHED_FIFO, the @resources
# system calls sched_setscheduler/sched_setaffinity, AF_UNIX/AF_NETLINK/AF_CAN) accounts for
# ~1.0 of it; 1.5 fails when any of the larger pieces (the empty capability bounding set, the
# system call filter, RestrictNamespaces=, RestrictAddressFamilies=) is dropped.
SCORE_THRESHOLD = 1.5
# Every check that may show exposure, each for a reason given in systemd/README.md.
ACCEPTED_EXPOSURES = {
    "PrivateNetwork=",                        # would hide can0
    "RestrictRealtime=",                      # would refuse SCHED_FIFO
    "SystemCallFilter=~@resources",           # sched_setscheduler, sched_setaffinity, setrlimit
    "RestrictAddressFamilies=~AF_UNIX",       # the notify socket, journald
    "RestrictAddressFamilies=~AF_NETLINK",    # interface state
    "RestrictAddressFamilies=~…",             # AF_CAN counts as "exotic"
    "RootDirectory=/RootImage=",              # runs from the host's /opt/fwid
    "ProcSubset=",                            # BLAS CPU detection reads /proc/cpuinfo
    "DeviceAllow=",                           # char-rtc:r, added by ProtectClock=yes itself
}


def _analyze(*args: str) -> subprocess.CompletedProcess[str]:
    if shutil.which("systemd-analyze") is None:
        pytest.fail("systemd-analyze not found: apt-get install systemd", pytrace=False)
    return subprocess.run(["systemd-analyze", *args], capture_output=True, text=True,
                          timeout=120)


def _unit_lines(path: Path) -> list[tuple[str, str, str]]:
    """(section, key, value) for every assignment; repeated keys stay repeated."""
    section, lines = "", []
    for raw in path.read_text().splitlines():
        line = raw.strip()
        if not line or line.startswith(("#", ";")):
            continue
        if line.startswith("["):
            section = line.strip("[]")
            continue
        key, _, value = line.partition("=")
        lines.append((section, key.strip(), value.strip()))
    return lines


def _values(path: Path, key: str) -> list[str]:
    return [value for _, k, value in _unit_lines(path) if k == key]


def _copy(directory: Path, text: str) -> Path:
    """A copy of the unit whose ExecStart is the venv's real fwid-daemon."""
    executable = Path(sys.executable).parent / "fwid-daemon"
    assert executable.exists(), f"{executable}: the project is not installed in this venv"
    directory.mkdir(exist_ok=True)
    copy = directory / UNIT.name
    copy.write_text(text.replace(INSTALLED_EXEC, str(executable)))
    return copy


def _verify_copy(tmp_path: Path, text: str) -> tuple[int, list[str]]:
    """verify a copy of the unit (see _copy) with warnings as errors; return the exit code
    and every stderr line that is about the unit."""
    copy = _copy(tmp_path / "verify", text)
    result = _analyze("verify", "--man=no", "--recursive-errors=yes", str(copy))
    about_unit = [line for line in result.stderr.splitlines()
                  if str(copy) in line or UNIT.name in line]
    print(result.stderr, end="")
    return result.returncode, about_unit


def test_verify_passes_with_warnings_as_errors(tmp_path):
    code, complaints = _verify_copy(tmp_path, UNIT.read_text())
    assert complaints == []
    assert code == 0


def test_verify_harness_catches_warnings(tmp_path):
    """Control: verify alone exits 0 on a warning; the harness does not."""
    bad = UNIT.read_text().replace("[Service]\n", "[Service]\nWatchdogSec=two seconds\n", 1)
    copy = _copy(tmp_path / "plain", bad)
    plain = _analyze("verify", "--man=no", str(copy))
    assert plain.returncode == 0 and "Failed to parse" in plain.stderr   # why we need both
    code, complaints = _verify_copy(tmp_path, bad)
    assert code != 0 and complaints


def test_verify_complains_about_the_missing_installed_binary(tmp_path):
    """Why verify runs on a copy: the unit's own ExecStart exists only on the target."""
    result = _analyze("verify", "--man=no", "--recursive-errors=yes", str(UNIT))
    if Path(INSTALLED_EXEC).exists():
        pytest.skip(f"{INSTALLED_EXEC} is installed here")
    assert result.returncode != 0
    assert "is not executable" in result.stderr


def test_security_exposure_score():
    result = _analyze("security", "--offline=yes", "--no-pager", str(UNIT))
    assert result.returncode == 0, result.stderr
    match = re.search(r"Overall exposure level for \S+: (\d+\.\d) (\w+)", result.stdout)
    assert match, result.stdout[-2000:]
    score, verdict = float(match.group(1)), match.group(2)
    print(f"\nsystemd-analyze security --offline=yes {UNIT.name}: {score} {verdict}")
    assert score <= SCORE_THRESHOLD
    readme = (SYSTEMD_DIR / "README.md").read_text()
    assert f"{score} {verdict}" in readme, "systemd/README.md does not state the current score"

    table = _analyze("security", "--offline=yes", "--json=short", str(UNIT))
    assert table.returncode == 0, table.stderr
    exposed = {row["name"] for row in json.loads(table.stdout)
               if row["exposure"] not in (None, "0.0")}
    assert exposed <= ACCEPTED_EXPOSURES, exposed - ACCEPTED_EXPOSURES


def test_unit_directives_the_daemon_relies_on():
    lines = _unit_lines(UNIT)
    service = {key: value for section, key, value in lines if section == "Service"}
    assert service["Type"] == "notify"
    assert service["NotifyAccess"] == "main"
    assert service["Restart"] == "on-failure"
    assert service["WatchdogSec"] == "2s"
    assert service["TimeoutStopSec"] == "3s"
    # READY=1 comes at the loop's first tick: a finite start timeout catches a hang before it,
    # the watchdog one after it; boot waits for the loop to run (default dependencies).
    unit = {key: value for section, key, value in lines if section == "Unit"}
    assert service["TimeoutStartSec"].endswith("s")
    assert 5 <= int(service["TimeoutStartSec"][:-1]) <= 60
    assert unit.get("DefaultDependencies", "yes") == "yes"
    for forbidden in ("RestrictRealtime", "PrivateNetwork", "CPUSchedulingPolicy",
                      "CPUSchedulingPriority"):
        assert forbidden not in service, f"{forbidden}= must not be set (systemd/README.md)"
    families = service["RestrictAddressFamilies"].split()
    assert families == ["AF_CAN", "AF_UNIX", "AF_NETLINK"]
    assert service["CapabilityBoundingSet"] == ""
    assert service["DynamicUser"] == "yes" or "User" in service

    # LimitRTPRIO admits the priority daemon.yaml asks for.
    settings = yaml.safe_load((REPO / "config" / "daemon.yaml").read_text())
    assert 0 < settings["loop"]["realtime_priority"] <= int(service["LimitRTPRIO"])
    assert service["LimitMEMLOCK"] == "infinity"          # loop.lock_memory may be enabled


def test_execstart_is_the_console_script_with_valid_options():
    (exec_start,) = _values(UNIT, "ExecStart")
    argv = shlex.split(exec_start)
    assert argv[0] == INSTALLED_EXEC
    scripts = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["scripts"]
    assert scripts[Path(argv[0]).name] == "fwid.daemon.cli:main"
    args = parse_args(argv[1:])                          # argparse exits on an unknown option
    assert args.channel == "can0"
    for option in (args.config, args.controller_config, args.vehicle):
        assert option.parent == Path("/etc/fwid")
        assert (REPO / "config" / option.name).exists(), f"no config/{option.name} to install"


def _networkd_keys() -> bytes:
    for candidate in ("/lib/systemd/systemd-networkd", "/usr/lib/systemd/systemd-networkd"):
        if Path(candidate).exists():
            return Path(candidate).read_bytes()
    pytest.fail("systemd-networkd not found: apt-get install systemd", pytrace=False)


@pytest.mark.parametrize("name", ["80-can0.network", "80-vcan0.netdev", "80-vcan0.network"])
def test_networkd_files_use_keys_this_networkd_knows(name):
    """networkd's own key table (gperf strings "Section.Key" in the binary) has every key."""
    binary = _networkd_keys()
    for section, key, _ in _unit_lines(SYSTEMD_DIR / name):
        assert b"\0" + f"{section}.{key}".encode() + b"\0" in binary, f"{name}: {section}.{key}"


def test_can0_bit_timing_matches_the_bus_contract():
    lines = {(s, k): v for s, k, v in _unit_lines(SYSTEMD_DIR / "80-can0.network")}
    assert lines[("Match", "Name")] == "can0"
    bitrate = lines[("CAN", "BitRate")]
    number, suffix = re.fullmatch(r"(\d+)([KMG]?)", bitrate).groups()
    bits = int(number) * {"": 1, "K": 1000, "M": 1000**2, "G": 1000**3}[suffix]
    baudrate = cantools.database.load_file(DBC_PATH).dbc.attributes["Baudrate"].value
    assert bits == baudrate == 500_000
    assert lines[("CAN", "SamplePoint")] == "87.5%"
    restart = lines[("CAN", "RestartSec")]
    assert _analyze("timespan", restart).returncode == 0
    assert restart not in ("0", "infinity"), "bus-off restart must be automatic"


def test_vcan0_netdev():
    netdev = {(s, k): v for s, k, v in _unit_lines(SYSTEMD_DIR / "80-vcan0.netdev")}
    network = {(s, k): v for s, k, v in _unit_lines(SYSTEMD_DIR / "80-vcan0.network")}
    assert netdev[("NetDev", "Kind")] == "vcan"
    assert netdev[("NetDev", "Name")] == network[("Match", "Name")] == "vcan0"
    settings = yaml.safe_load((REPO / "config" / "daemon.yaml").read_text())
    assert settings["bus"]["channel"] == "vcan0"


def test_on_failure_example_verifies(tmp_path):
    """The OnFailure= example: the drop-in next to a copy of the unit, the failure unit beside
    it; verify (warnings as errors) loads all three."""
    copy = _copy(tmp_path / "verify", UNIT.read_text())
    dropin = copy.parent / f"{UNIT.name}.d"
    dropin.mkdir()
    (dropin / "on-failure.conf").write_text(
        (SYSTEMD_DIR / f"{UNIT.name}.d" / "on-failure.conf").read_text())
    failed = SYSTEMD_DIR / "fwid-daemon-failed.service"
    (copy.parent / failed.name).write_text(failed.read_text())
    result = _analyze("verify", "--man=no", "--recursive-errors=yes", str(copy),
                      str(copy.parent / failed.name))
    print(result.stderr, end="")
    assert result.returncode == 0
    assert not [line for line in result.stderr.splitlines() if "fwid-daemon" in line]
    (on_failure,) = _values(dropin / "on-failure.conf", "OnFailure")
    assert on_failure == failed.name
    assert "RestartMode" not in (dropin / "on-failure.conf").read_text()   # 252 rejects it
