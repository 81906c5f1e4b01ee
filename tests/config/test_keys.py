"""SecOC key files: a missing or malformed key is one line and exit 78, in-process and through
the real fwid-daemon and fwid-plant; systemd's credentials directory is found by itself."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from fwid.config.keys import (
    TEST_KEY_DIR,
    key_directory,
    load_key,
    load_key_ring,
    load_node_security,
)
from fwid.config.loader import EX_CONFIG, ConfigError

KEY_HEX = "00112233445566778899aabbccddeeff"


def key_dir(tmp_path: Path, c2v: str = KEY_HEX, v2c: str = KEY_HEX[::-1],
            mode: int = 0o600) -> Path:
    directory = tmp_path / "keys"
    directory.mkdir()
    for name, text in (("ctrl_to_vehicle", c2v), ("vehicle_to_ctrl", v2c)):
        path = directory / f"{name}.key"
        path.write_text(text + "\n")
        path.chmod(mode)
    return directory


def test_a_private_key_file_loads(tmp_path):
    ring = load_key_ring(key_dir(tmp_path))
    assert ring.key("ctrl_to_vehicle") == bytes.fromhex(KEY_HEX) and not ring.test_keys


def test_the_repository_test_keys_are_marked_and_allowed_world_readable():
    ring = load_key_ring(TEST_KEY_DIR)
    assert ring.test_keys
    assert (TEST_KEY_DIR / "ctrl_to_vehicle.key").read_text().startswith(
        "# TEST KEY - NOT SECRET")


@pytest.mark.parametrize(("content", "mode", "message"), [
    (KEY_HEX, 0o644, "readable by group or others (mode 0644)"),
    (KEY_HEX, 0o640, "readable by group or others"),
    (KEY_HEX[:-2], 0o600, "the key is not 32 hex digits"),
    (KEY_HEX[:-1] + "g", 0o600, "the key is not 32 hex digits"),
    (KEY_HEX + "\n" + KEY_HEX, 0o600, "found 2 non-comment lines"),
    ("# only a comment", 0o600, "found 0 non-comment lines"),
    ("0" * 32, 0o600, "all zero"),
])
def test_malformed_or_exposed_keys_are_refused(tmp_path, content, mode, message):
    path = tmp_path / "k.key"
    path.write_text(content + "\n")
    path.chmod(mode)
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
        load_key(path)


def test_a_missing_key_and_equal_keys_are_refused(tmp_path):
    with pytest.raises(ConfigError, match="key file missing"):
        load_key(tmp_path / "nothing.key")
    with pytest.raises(ConfigError, match="same key"):
        load_key_ring(key_dir(tmp_path, v2c=KEY_HEX))


def test_systemd_credentials_directory_is_the_default(tmp_path, monkeypatch):
    monkeypatch.setenv("CREDENTIALS_DIRECTORY", str(tmp_path))
    assert key_directory(None) == tmp_path
    monkeypatch.delenv("CREDENTIALS_DIRECTORY")
    with pytest.raises(ConfigError, match="no keys: pass --key-dir"):
        key_directory(None)


def test_a_corrupt_freshness_state_is_a_config_error(tmp_path):
    state = tmp_path / "state"
    state.mkdir()
    (state / "freshness-STAB_CTRL").write_text("not a number\n")
    with pytest.raises(ConfigError, match="not a freshness bound"):
        load_node_security("STAB_CTRL", TEST_KEY_DIR, state)


@pytest.mark.parametrize("program", ["fwid.daemon.cli", "fwid.plant_emulator.cli"])
@pytest.mark.parametrize("case", ["missing", "exposed", "malformed"])
def test_the_real_programs_exit_78_with_one_line(tmp_path, program, case):
    directory = key_dir(tmp_path)
    if case == "missing":
        (directory / "vehicle_to_ctrl.key").unlink()
    elif case == "exposed":
        (directory / "ctrl_to_vehicle.key").chmod(0o644)
    else:
        (directory / "ctrl_to_vehicle.key").write_text("xyz\n")
    env = {k: v for k, v in os.environ.items() if k != "CREDENTIALS_DIRECTORY"}
    result = subprocess.run([sys.executable, "-m", program, "--key-dir", str(directory),
                             "--state-dir", str(tmp_path / "state"), "--channel", "vcan0"],
                            capture_output=True, text=True, timeout=60, env=env)
    assert result.returncode == EX_CONFIG, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("config error: ") and "key" in lines[0], \
        result.stderr
    assert not (tmp_path / "state").exists()       # nothing written before the keys are good


def test_the_daemon_without_any_key_source_names_both_ways(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "CREDENTIALS_DIRECTORY"}
    result = subprocess.run([sys.executable, "-m", "fwid.daemon.cli", "--channel", "vcan0"],
                            capture_output=True, text=True, timeout=60, env=env)
    assert result.returncode == EX_CONFIG
    assert "--key-dir" in result.stderr and "LoadCredential=" in result.stderr
