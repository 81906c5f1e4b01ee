"""Hostile but fair configuration files (issue 17): each is refused with one bounded line naming
the file (and the key where there is one), exit 78, within a second, never a traceback.

Every case edits the shipped file's text, so the rest of the file stays valid and the case is
exactly the one mistake."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from fwid.config.loader import (
    EX_CONFIG,
    MAX_DEPTH,
    MAX_FILE_BYTES,
    MAX_ITEMS,
    ConfigError,
    describe,
    error_line,
    load_file,
    parse_text,
)
from fwid.config.vehicle import CONFIG_DIR
from fwid.daemon.settings import DaemonSettings
from fwid.plant_emulator.settings import PlantSettings

ROOT = Path(__file__).resolve().parents[2]
DAEMON_YAML = (CONFIG_DIR / "daemon.yaml").read_text()
PLANT_YAML = (CONFIG_DIR / "plant.yaml").read_text()
LINE_LIMIT = 400     # characters of the printed error line (MAX_MESSAGE plus the prefix)


def laughs(levels: int, width: int = 10) -> str:
    """A flow list of ``levels`` anchored lists, each ``width`` aliases of the one before:
    ``width ** levels`` values once the aliases are expanded, a few KB of text."""
    parts = ["&l0 [" + ", ".join(["lol"] * width) + "]"]
    parts += [f"&l{i} [" + ", ".join([f"*l{i - 1}"] * width) + "]" for i in range(1, levels)]
    return "[" + ", ".join(parts) + "]"


def set_value(text: str, key: str, value: str) -> str:
    """Replace the value of the first ``key:`` line (keeping its indentation)."""
    pattern = re.compile(rf"^(\s*){re.escape(key)}:.*$", re.M)
    assert pattern.search(text), key
    return pattern.sub(lambda m: f"{m.group(1)}{key}: {value}", text, count=1)


def insert_after(text: str, key: str, line: str) -> str:
    """Insert ``line`` (same indentation) after the first ``key:`` line."""
    pattern = re.compile(rf"^(\s*){re.escape(key)}:.*$", re.M)
    match = pattern.search(text)
    assert match, key
    return text[: match.end()] + f"\n{match.group(1)}{line}" + text[match.end():]


# (case id, program, file text or bytes, what the line must say)
DAEMON_CASES: list[tuple[str, str | bytes, str]] = [
    ("billion-laughs-rate_hz", set_value(DAEMON_YAML, "rate_hz", laughs(9)),
     "more than 20000 values (aliases expanded)"),
    ("billion-laughs-6-levels", set_value(DAEMON_YAML, "rate_hz", laughs(6)),
     "more than 20000 values"),
    ("billion-laughs-cpu_affinity", set_value(DAEMON_YAML, "cpu_affinity", laughs(9)),
     "aliases expanded"),
    ("billion-laughs-channel", set_value(DAEMON_YAML, "channel", laughs(9)), "aliases expanded"),
    ("recursive-alias", set_value(DAEMON_YAML, "cpu_affinity", "&a [*a]"), "recursive alias"),
    ("non-utf8-comment", DAEMON_YAML.replace("# The controller", "# The contr\xf6ller")
     .encode("latin-1"), "not UTF-8: byte 0xF6 at line 1"),
    ("5000-digit-int", set_value(DAEMON_YAML, "error_threshold", "1" * 5000),
     "an integer of 5000 digits"),
    ("400-digit-int-in-float", set_value(DAEMON_YAML, "max_torque", "9" * 400),
     "an integer of 400 digits"),
    ("100k-deep-nesting", set_value(DAEMON_YAML, "cpu_affinity",
                                    "[" * 100_000 + "]" * 100_000),
     f"nested deeper than {MAX_DEPTH} levels"),
    ("100k-deep-mappings", set_value(DAEMON_YAML, "cpu_affinity",
                                     "{a: " * 40_000 + "1" + "}" * 40_000),
     f"nested deeper than {MAX_DEPTH} levels"),
    ("mixed-key-types", insert_after(DAEMON_YAML, "inputs", "  1: 2\n  zzz: 3"),
     "key 1 is not a string"),
    ("duplicate-key", insert_after(DAEMON_YAML, "max_torque", "max_torque: 2000.0"),
     "duplicate key 'max_torque' (first at line"),
    ("base-60", set_value(DAEMON_YAML, "rate_hz", "1:30"),
     "loop.rate_hz: expected a number, got '1:30'"),
    ("octal-looking", set_value(DAEMON_YAML, "error_threshold", "010"),
     "inputs.error_threshold: expected an integer, got '010'"),
    ("yes-is-not-true", set_value(DAEMON_YAML, "freeze_gc", "yes"),
     "loop.freeze_gc: expected true or false, got 'yes'"),
    ("backoff-min-above-max", set_value(DAEMON_YAML, "reconnect_backoff_min", "5.0"),
     "bus.reconnect_backoff_min: 5.0 s is above reconnect_backoff_max"),
    ("empty-channel", set_value(DAEMON_YAML, "channel", '""'), "bus.channel: empty"),
    ("unknown-interface", set_value(DAEMON_YAML, "interface", "sockectan"),
     "bus.interface: 'sockectan' is not a python-can interface"),
    ("newline-in-key", insert_after(DAEMON_YAML, "max_torque",
                                    '"max\\nINFO forged log line": 1'),
     "is not a name"),
    ("1M-cpu_affinity", set_value(DAEMON_YAML, "cpu_affinity", "[" + "0," * 1_000_000 + "0]"),
     f"larger than {MAX_FILE_BYTES} bytes"),
    ("2000-cpu_affinity", set_value(DAEMON_YAML, "cpu_affinity", "[" + "0," * 2000 + "0]"),
     f"more than {MAX_ITEMS} entries"),
    ("huge-string", set_value(DAEMON_YAML, "channel", "x" * 200_000),
     "characters)' is not a network interface name"),
    ("python-tag", set_value(DAEMON_YAML, "channel", "!!python/object:os.system x"),
     "is not allowed in a configuration file"),
    ("timestamp-is-a-string", set_value(DAEMON_YAML, "rate_hz", "2001-12-14"),
     "expected a number, got '2001-12-14'"),
    ("merge-key", insert_after(DAEMON_YAML, "safety", "  <<: {max_torque: 2000.0}"),
     "safety.<<: unknown key"),
]


def check_line(line: str, path: Path, expected: str) -> None:
    assert "\n" not in line and len(line) <= LINE_LIMIT, line[:500]
    assert str(path) in line, line
    assert expected in line, line


def write(tmp_path: Path, name: str, content: str | bytes) -> Path:
    path = tmp_path / name
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content)
    return path


@pytest.mark.parametrize(("content", "expected"), [(c, e) for _, c, e in DAEMON_CASES],
                         ids=[case for case, _, _ in DAEMON_CASES])
def test_daemon_file_refused_in_one_bounded_line_within_a_second(tmp_path, content, expected):
    path = write(tmp_path, "daemon.yaml", content)
    start = time.monotonic()
    with pytest.raises(ConfigError) as caught:
        load_file(path, DaemonSettings)
    took = time.monotonic() - start
    check_line(error_line(caught.value), path, expected)
    assert took < 1.0, took


def test_plant_billion_laughs_under_sensors_noise(tmp_path):
    text = PLANT_YAML.replace("  noise:\n", f"  noise: {laughs(9)}\n  unused:\n", 1)
    path = write(tmp_path, "plant.yaml", text)
    start = time.monotonic()
    with pytest.raises(ConfigError) as caught:
        load_file(path, PlantSettings)
    assert time.monotonic() - start < 1.0
    check_line(error_line(caught.value), path, "aliases expanded")


def _run(program: str, option: str, path: Path) -> tuple[subprocess.CompletedProcess, float]:
    start = time.monotonic()
    result = subprocess.run([sys.executable, "-m", program, option, str(path),
                             "--channel", "does-not-exist0"],
                            capture_output=True, text=True, timeout=60, cwd=ROOT)
    return result, time.monotonic() - start


def _daemon(*argv: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    """fwid-daemon with ``argv``, as a user starts it, its output captured."""
    return subprocess.run([sys.executable, "-m", "fwid.daemon.cli", *argv],
                          capture_output=True, text=True, timeout=60, cwd=ROOT, env=env)


@pytest.fixture(scope="module")
def startup_time(tmp_path_factory) -> Callable[[str], float]:
    """Seconds a program takes to refuse a trivially wrong file (start-up and imports: about
    0.4 s natively, 2 s in user-mode Linux), printed beside each hostile case's time. Not
    asserted: on a shared machine both vary by more than the difference; the in-process tests
    above bound the loader itself (every case well under 1 s, where billion laughs took more
    than 150 s)."""
    cache: dict[str, float] = {}

    def measure(program: str) -> float:
        if program not in cache:
            path = tmp_path_factory.mktemp("baseline") / "bad.yaml"
            path.write_text("unknown_key: 1\n")
            result, took = _run(program, "--config", path)
            assert result.returncode == EX_CONFIG, result.stderr
            cache[program] = took
        return cache[program]

    return measure


@pytest.mark.parametrize(("content", "expected"), [(c, e) for _, c, e in DAEMON_CASES],
                         ids=[case for case, _, _ in DAEMON_CASES])
def test_fwid_daemon_exits_78_with_one_line(tmp_path, startup_time, content, expected):
    path = write(tmp_path, "daemon.yaml", content)
    baseline = startup_time("fwid.daemon.cli")
    result, took = _run("fwid.daemon.cli", "--config", path)
    assert result.returncode == EX_CONFIG, result.stderr[-2000:]
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr[-2000:]
    check_line(lines[0], path, expected)
    print(f"exit 78 after {took:.2f} s (a trivially wrong file: {baseline:.2f} s)")


@pytest.mark.parametrize(("case", "mutate"), [
    ("billion-laughs-noise",
     lambda t: t.replace("  noise:\n", f"  noise: {laughs(9)}\n  unused:\n", 1)),
    ("non-utf8", lambda t: ("# \xff\n" + t).encode("latin-1")),
    ("deep-nesting", lambda t: t + "x: " + "[" * 100_000 + "]" * 100_000 + "\n"),
    ("huge-int", lambda t: set_value(t, "rollover_tilt", "7" * 5000)),
])
def test_fwid_plant_exits_78_with_one_line(tmp_path, startup_time, case, mutate):
    path = write(tmp_path, "plant.yaml", mutate(PLANT_YAML))
    baseline = startup_time("fwid.plant_emulator.cli")
    result, took = _run("fwid.plant_emulator.cli", "--config", path)
    assert result.returncode == EX_CONFIG, result.stderr[-2000:]
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and str(path) in lines[0], result.stderr[-2000:]
    assert len(lines[0]) <= LINE_LIMIT
    print(f"exit 78 after {took:.2f} s (a trivially wrong file: {baseline:.2f} s)")


@pytest.mark.parametrize(("argv", "expected"), [
    (["--interface", "nonsense"], "'nonsense' is not a python-can interface"),
    (["--channel", ""], "channel: empty"),
    (["--channel", "can0 can1"], "contains white space"),
])
def test_daemon_command_line_bus_is_checked_too(argv, expected):
    result = _daemon(*argv)
    assert result.returncode == EX_CONFIG, result.stderr
    assert len(result.stderr.splitlines()) == 1 and expected in result.stderr, result.stderr


def test_max_torque_above_the_motor_peak_is_refused(tmp_path):
    """Both files valid on their own; together the limiter would allow more than the motor."""
    path = write(tmp_path, "daemon.yaml", set_value(DAEMON_YAML, "max_torque", "1500.0"))
    result = _daemon("--config", str(path))
    assert result.returncode == EX_CONFIG, result.stderr
    assert "safety.max_torque: 1500.0 N m is above the motor's peak torque" in result.stderr


def test_a_limiter_slower_than_the_plan_is_refused(tmp_path):
    """Both files valid on their own; together the limiter would clip what the MPC plans (the
    plan's increments counted from commands that were never sent). A limiter faster than the
    plan is a looser safety net and starts."""
    slow = write(tmp_path, "daemon.yaml", set_value(DAEMON_YAML, "max_torque_rate", "5000.0"))
    result = _daemon("--config", str(slow))
    assert result.returncode == EX_CONFIG, result.stderr
    assert len(result.stderr.splitlines()) == 1, result.stderr
    assert ("mpc.torque_rate_max: 10000.0 N m/s is above the safety limiter's"
            in result.stderr and "safety.max_torque_rate 5000.0 N m/s" in result.stderr)
    fast = write(tmp_path, "fast.yaml", set_value(DAEMON_YAML, "max_torque_rate", "20000.0"))
    result = _daemon("--config", str(fast),
                     env={k: v for k, v in os.environ.items() if k != "CREDENTIALS_DIRECTORY"})
    # past the cross-checks, stopped by the next step (no keys given)
    assert result.returncode == EX_CONFIG and "no keys" in result.stderr, result.stderr


@pytest.mark.parametrize(("text", "value"), [
    ("a: 1e3", 1000.0), ("a: -2.5E-3", -0.0025), ("a: .5", 0.5), ("a: 10.", 10.0),
    ("a: 0", 0), ("a: -7", -7), ("a: +3", 3), ("a: .inf", float("inf")),
    ("a: true", True), ("a: False", False), ("a: ~", None), ("a:", None),
    ("a: 1:30", "1:30"), ("a: 0x10", "0x10"), ("a: 1_000", "1_000"), ("a: on", "on"),
    ("a: '12'", "12"), ("a: !!float 3", 3.0), ("a: !!str 3", "3"),
])
def test_yaml_1_2_core_scalars(text, value):
    assert parse_text(text) == {"a": value}


def test_aliases_within_bounds_still_work():
    assert parse_text("a: &x [1, 2]\nb: *x\n") == {"a": [1, 2], "b": [1, 2]}


@pytest.mark.parametrize(("value", "shown"), [
    (10 ** 5000, "an integer of about 5001 digits"), ("x" * 10_000, "(10000 characters)"),
    (list(range(10**6)), "a list of 1000000 items"), ({"a": 1}, "a mapping of 1 keys"),
    ("a\nb", r"'a\\nb'"), (None, "null"),
], ids=["huge-int", "long-string", "long-list", "mapping", "newline", "null"])
def test_describe_is_bounded(value, shown):
    text = describe(value)
    assert shown in text and len(text) < 80 and "\n" not in text
