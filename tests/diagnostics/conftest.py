"""Fixtures of the diagnostics tests: the contract, a decoder, and a way to run the CLI."""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from dbc.contract import Contract
from diagnostics.decode import FastDecoder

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
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-m", "diagnostics.cli", *args], input=stdin,
                          capture_output=True, text=True, timeout=timeout, env=env, cwd=ROOT)
    return Result(done.returncode, done.stdout, done.stderr)


@pytest.fixture
def cli():
    return run_cli


@pytest.fixture
def vcan() -> str:
    """The HIL channel; its absence is a failure, never a skip."""
    from rig.processes import RigError, require_interface
    try:
        require_interface(CHANNEL)
    except RigError as error:
        pytest.fail(str(error), pytrace=False)
    return CHANNEL
