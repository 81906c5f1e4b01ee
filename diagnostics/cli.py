"""``fwid-diag``: candump-style, DBC-aware diagnostics (live decode, summary, record, replay)."""

from __future__ import annotations

import argparse
import sys


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="fwid-diag",
        description="candump-style DBC-aware diagnostics of the chassis bus: live decode with "
                    "contract verdicts, summary view, recording and replay. Not yet available.")
    parser.parse_args(argv)
    print("fwid-diag: not yet implemented (see the diagnostics issue)", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
