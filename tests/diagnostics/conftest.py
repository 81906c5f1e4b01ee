"""Fixtures of the diagnostics tests: the contract, a decoder, and a way to run the CLI."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from fwid.dbc import DBC_PATH
from fwid.dbc.contract import Contract
from fwid.diagnostics.decode import FastDecoder

ROOT = Path(__file__).resolve().parents[2]
CHANNEL = os.environ.get("FWID_HIL_CHANNEL", "vcan0")


@pytest.fixture(scope="session")
def contract() -> Contract:
    return Contract()


@pytest.fixture
def decoder(contract: Contract) -> FastDecoder:
    return FastDecoder(contract)


@dataclass
class Result:
    returncode: int
    stdout: str
    stderr: str


def run_cli(*args: str, stdin: str | None = None, timeout: float = 60.0) -> Result:
    """``fwid-diag`` as a separate process, as a user runs it."""
    done = subprocess.run([sys.executable, "-m", "fwid.diagnostics.cli", *args], input=stdin,
                          capture_output=True, text=True, timeout=timeout, cwd=ROOT)
    return Result(done.returncode, done.stdout, done.stderr)


@pytest.fixture
def cli():
    return run_cli


@pytest.fixture
def vcan() -> str:
    """The HIL channel; its absence is a failure, never a skip."""
    from fwid.rig.processes import RigError, require_interface
    try:
        require_interface(CHANNEL)
    except RigError as error:
        pytest.fail(str(error), pytrace=False)
    return CHANNEL


CANTOOLS_LINE = re.compile(r"^\((?P<t>[\d.]+)\) (?P<ch>\S+) (?P<id>[0-9A-F]+)#(?P<data>\S*) :: "
                           r"(?P<name>\w+)\((?P<body>.*)\)$")


def parse_cantools(output: str) -> list[tuple[str, dict[str, str]]]:
    """``cantools decode -s`` lines -> (message, {signal: 'value[ unit]'})."""
    decoded = []
    for line in output.splitlines():
        match = CANTOOLS_LINE.match(line)
        assert match, line
        fields = dict(item.split(": ", 1) for item in match["body"].split(", "))
        decoded.append((match["name"], fields))
    return decoded


def _cantools_decode(log: Path) -> list[tuple[str, dict[str, str]]]:
    cantools = shutil.which("cantools") or str(Path(sys.executable).parent / "cantools")
    done = subprocess.run([cantools, "decode", "-s", str(DBC_PATH)], stdin=log.open(),
                          capture_output=True, text=True, check=True)
    return parse_cantools(done.stdout)


def _same_as_cantools(records: list[dict], reference: list[tuple[str, dict[str, str]]]
                            ) -> None:
    assert len(records) == len(reference)
    for record, (name, fields) in zip(records, reference, strict=True):
        assert record["message"] == name
        assert set(record["signals"]) == set(fields)
        for signal, text in fields.items():
            value, _, unit = text.partition(" ")
            assert record["units"].get(signal, "") == unit, (name, signal)
            if signal in record["labels"]:
                assert record["labels"][signal] == value, (name, signal)
            else:
                assert record["signals"][signal] == pytest.approx(float(value), abs=1e-9), \
                    (name, signal, text)



@pytest.fixture
def cantools_decode():
    """``cantools decode -s`` of a candump -L file -> [(message, {signal: 'value[ unit]'})]."""
    return _cantools_decode


@pytest.fixture
def same_as_cantools():
    """Assert that fwid-diag JSON records (with --e2e) say what cantools decode says."""
    return _same_as_cantools
