"""Start-up shared by the fwid-* programs: the ``--log-level`` option and the log format."""

from __future__ import annotations

import argparse
import logging
import sys

LOG_LEVELS = ("DEBUG", "INFO", "WARNING", "ERROR")
LOG_FORMAT = "%(asctime)s %(name)s %(levelname)s %(message)s"


def add_log_level_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--log-level", default="INFO", choices=LOG_LEVELS,
                        help="log lines on stderr from this level up (default INFO)")


def setup_logging(level: str) -> None:
    """Log to stderr from ``level`` up, one line per record in :data:`LOG_FORMAT`."""
    logging.basicConfig(stream=sys.stderr, level=level, format=LOG_FORMAT)
