"""The bus contract: the DBC file and the code that applies its alive counters and CRCs.

Shared by the daemon, the plant emulator and the diagnostics; imports nothing of theirs.
"""

from pathlib import Path

DBC_PATH = Path(__file__).resolve().parent / "fwid_chassis.dbc"
