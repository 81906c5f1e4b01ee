"""The SecOC keys: one AES-128 key per direction, each in its own file.

A key file is at most 4 KiB of ASCII: comment lines starting with ``#`` and exactly one line of
32 hex digits. It must be readable by the service alone (no group or other permission bits, as
systemd's ``LoadCredential=`` delivers it), unless it is one of the repository's test keys,
which say so in their first line (``# TEST KEY - NOT SECRET``) and are logged as such. Every
problem is a :class:`ConfigError` (one line, exit 78).
"""

from __future__ import annotations

import argparse
import logging
import os
import stat
from dataclasses import dataclass
from pathlib import Path

from fwid.config.loader import ConfigError
from fwid.config.vehicle import CONFIG_DIR
from fwid.dbc.secoc import (
    DIRECTIONS,
    KEY_BYTES,
    MAX_DELTA,
    RESYNC_CYCLES,
    FreshnessCounter,
    FreshnessError,
    NodeSecurity,
    Signer,
    Verifier,
    freshness_state_file,
    node_security,
)

TEST_KEY_DIR = CONFIG_DIR / "test-keys"
TEST_KEY_MARK = "# TEST KEY - NOT SECRET"
MAX_KEY_FILE_BYTES = 4096
CREDENTIALS_VARIABLE = "CREDENTIALS_DIRECTORY"   # set by systemd for LoadCredential=


@dataclass(frozen=True)
class KeyRing:
    keys: dict[str, bytes]      # direction -> 16-byte key
    test_keys: bool             # any of them is a marked test key

    def key(self, direction: str) -> bytes:
        return self.keys[direction]


def key_file(directory: Path, direction: str) -> Path:
    return directory / f"{direction}.key"


def load_key(path: Path) -> tuple[bytes, bool]:
    """(key, is a test key) from ``path``; ConfigError naming the file and the problem."""
    try:
        info = path.stat()
        if not stat.S_ISREG(info.st_mode):
            raise ConfigError(f"{path}: not a regular file")
        if info.st_size > MAX_KEY_FILE_BYTES:
            raise ConfigError(f"{path}: larger than {MAX_KEY_FILE_BYTES} bytes")
        raw = path.read_bytes()
    except FileNotFoundError:
        raise ConfigError(f"{path}: key file missing") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the key: {exc.strerror}") from None
    try:
        text = raw.decode("ascii")
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not ASCII") from None
    test_key = text.startswith(TEST_KEY_MARK)
    if not test_key and info.st_mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise ConfigError(f"{path}: readable by group or others (mode "
                          f"{stat.S_IMODE(info.st_mode):04o}); it must be the service's alone "
                          "(chmod 600, or systemd LoadCredential=)")
    lines = [line.strip() for line in text.splitlines()]
    values = [line for line in lines if line and not line.startswith("#")]
    if len(values) != 1:
        raise ConfigError(f"{path}: expected one line of {2 * KEY_BYTES} hex digits, "
                          f"found {len(values)} non-comment lines")
    value = values[0]
    if len(value) != 2 * KEY_BYTES or any(c not in "0123456789abcdefABCDEF" for c in value):
        raise ConfigError(f"{path}: the key is not {2 * KEY_BYTES} hex digits")
    key = bytes.fromhex(value)
    if not any(key):
        raise ConfigError(f"{path}: the key is all zero")
    return key, test_key


def load_key_ring(directory: Path) -> KeyRing:
    """Both directions' keys from ``directory`` (ctrl_to_vehicle.key, vehicle_to_ctrl.key)."""
    keys: dict[str, bytes] = {}
    test = False
    for direction in DIRECTIONS:
        keys[direction], is_test = load_key(key_file(directory, direction))
        test = test or is_test
    if keys[DIRECTIONS[0]] == keys[DIRECTIONS[1]]:
        raise ConfigError(f"{directory}: both directions have the same key")
    return KeyRing(keys, test)


def key_directory(option: Path | None) -> Path:
    """Where the keys are: ``--key-dir``, else systemd's credentials directory."""
    if option is not None:
        return option
    credentials = os.environ.get(CREDENTIALS_VARIABLE)
    if credentials:
        return Path(credentials)
    raise ConfigError(f"no keys: pass --key-dir DIR or run under systemd with LoadCredential= "
                      f"(${CREDENTIALS_VARIABLE}); test keys only: --key-dir {TEST_KEY_DIR}")


def state_directory(option: Path | None) -> Path:
    """Where the freshness bounds persist: ``--state-dir``, else systemd's ``$STATE_DIRECTORY``
    (StateDirectory=), else ``~/.local/state/fwid``."""
    if option is not None:
        return option
    state = os.environ.get("STATE_DIRECTORY")
    if state:
        return Path(state.split(":")[0])
    return Path.home() / ".local" / "state" / "fwid"


def published_key_ring() -> KeyRing:
    """The repository's published test keys (the offline runner, unit tests, the demo)."""
    return load_key_ring(TEST_KEY_DIR)


def add_security_options(parser: argparse.ArgumentParser) -> None:
    """``--key-dir`` and ``--state-dir``, read by :func:`load_node_security`."""
    parser.add_argument("--key-dir", type=Path,
                        help="directory with ctrl_to_vehicle.key and vehicle_to_ctrl.key "
                             "(default: systemd's $CREDENTIALS_DIRECTORY, LoadCredential=)")
    parser.add_argument("--state-dir", type=Path,
                        help="where the freshness bound persists (default: $STATE_DIRECTORY, "
                             "else ~/.local/state/fwid)")


def load_node_security(node: str, key_dir: Path | None, state_dir: Path | None
                       ) -> NodeSecurity:
    """A node's keys and persisted freshness bound from its command-line options; every
    problem (missing or malformed key, unreadable or unwritable freshness state) is a
    ConfigError. Test keys are allowed and said so in one log line."""
    ring = load_key_ring(key_directory(key_dir))
    if ring.test_keys:
        logging.getLogger("fwid.security").warning(
            "using the repository's TEST keys: not secret, never on a vehicle")
    try:
        return node_security(node, ring.keys,
                             freshness_state_file(state_directory(state_dir), node))
    except FreshnessError as exc:
        raise ConfigError(str(exc)) from None


def published_signers() -> dict[str, Signer]:
    """Both directions' signers with the test keys, freshness in memory (synthetic traffic)."""
    return {d: Signer(k, FreshnessCounter(None)) for d, k in published_key_ring().keys.items()}


def published_verifiers() -> dict[str, Verifier]:
    """Both directions' verifiers with the test keys (diagnostics of a test-rig recording)."""
    return {d: Verifier(k, MAX_DELTA, RESYNC_CYCLES) for d, k in published_key_ring().keys.items()}
