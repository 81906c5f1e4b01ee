"""``fwid-offline``: run manoeuvres with plant and controller in one process, lockstep."""

from __future__ import annotations

import argparse
import sys


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="fwid-offline",
        description="Offline lockstep runner: plant emulator and controller core on a simulated "
                    "clock, frames through the DBC codec. Not yet available.")
    parser.parse_args(argv)
    print("fwid-offline: not yet implemented (see the closed-loop evidence issue)",
          file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
