"""``fwid-diag``: candump-style, DBC-aware diagnostics (live decode, summary, record, replay).

Every failure the user can cause (missing interface, unreadable log, bad filter, a --dbc file
that is missing, not a DBC or without the contract's E2E signals, a closed standard output) is
one line on stderr and a non-zero exit code, never a traceback; Ctrl-C or SIGTERM ends cleanly
with exit code 0. Times of .asc files are read and written as UTC (see logfile.py).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import logging
import os
import signal
import sys
import time
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import IO

from fwid.config.keys import load_key_ring
from fwid.config.loader import ConfigError
from fwid.dbc.contract import Contract
from fwid.diagnostics.decode import FastDecoder
from fwid.diagnostics.dump import dump
from fwid.diagnostics.filters import FilterError, Selection
from fwid.diagnostics.frames import Frame
from fwid.diagnostics.live import LiveSource, SourceError
from fwid.diagnostics.logfile import LogError, RotatingRecorder, read_log
from fwid.diagnostics.record import record
from fwid.diagnostics.replay import ReplayError, Sender, replay
from fwid.diagnostics.summary import BusSummary, render_text

EXIT_USAGE = 2
EXIT_FAILURE = 1


class UsageError(Exception):
    pass


def _add_bus(parser: argparse.ArgumentParser, log: bool) -> None:
    parser.add_argument("--channel", default=None,
                        help="CAN channel (default vcan0), e.g. vcan0, can0")
    parser.add_argument("--interface", default="socketcan",
                        help="python-can interface: socketcan (default), virtual, ...")
    if log:
        parser.add_argument("--log", metavar="FILE",
                            help="decode a log instead of a bus: candump -L (.log, or - for "
                                 "stdin), or any python-can format by suffix (.asc, .blf, ...)")
    parser.add_argument("--duration", type=float, default=0.0, metavar="S",
                        help="stop after S seconds (default: until Ctrl-C)")


def _add_selection(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--filter", "-f", action="append", default=[], metavar="ID:MASK",
                        help="candump filter, hex: ID:MASK passes id&mask == ID&mask, ID~MASK "
                             "the others; repeat to OR them")
    parser.add_argument("--message", "-m", action="append", default=[], metavar="NAME",
                        help="only this DBC message (repeatable, ORed with --filter)")
    parser.add_argument("--signal", "-s", action="append", default=[], metavar="REGEX",
                        help="only signals matching REGEX (case-insensitive, repeatable); "
                             "frames without one are dropped")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="fwid-diag",
        description="candump-style, DBC-aware diagnostics of the chassis bus: decode with "
                    "contract verdicts, summary view, recording and replay.")
    parser.add_argument("--dbc", default=None, help="DBC file (default: the project's contract)")
    parser.add_argument("--key-dir", default=None, metavar="DIR",
                        help="verify the secured messages with the keys in DIR "
                             "(ctrl_to_vehicle.key, vehicle_to_ctrl.key); without it they "
                             "are 'unverified'")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = commands.add_parser("dump", help="one line per frame (live or from a log)")
    _add_bus(p, log=True)
    _add_selection(p)
    p.add_argument("--json", action="store_true", help="JSON lines instead of text")
    p.add_argument("--count", "-n", type=int, default=0, metavar="N",
                   help="stop after N printed frames")
    p.add_argument("--e2e", action="store_true", help="also print CRC8 and ALIVE_COUNTER")
    p.add_argument("--no-errors", action="store_true", help="hide error frames")

    p = commands.add_parser("summary", help="rates, jitter, errors, bus load, controller status")
    _add_bus(p, log=True)
    p.add_argument("--bitrate", type=int, default=500_000, help="bit rate for the bus load")
    p.add_argument("--interval", type=float, default=1.0, metavar="S",
                   help="refresh interval live (s)")
    p.add_argument("--json", action="store_true", help="one JSON object per refresh")
    p.add_argument("--no-values", action="store_true", help="leave out the last values")

    p = commands.add_parser("record", help="record a bus into a log file")
    _add_bus(p, log=False)
    p.add_argument("out", metavar="OUT", help="OUT.log (candump -L), .asc, .blf, ... by suffix")
    p.add_argument("--rotate-size", type=int, default=0, metavar="BYTES",
                   help="start a new file OUT.NNN.suffix at this size")
    p.add_argument("--rotate-time", type=float, default=0.0, metavar="S",
                   help="start a new file every S seconds")
    p.add_argument("--count", "-n", type=int, default=0, metavar="N",
                   help="stop after N frames")

    p = commands.add_parser("replay", help="send a log onto a bus")
    p.add_argument("log", metavar="LOG", help="log file (candump -L .log, .asc, .blf, ..., -)")
    p.add_argument("--channel", default=None, help="CAN channel (default vcan0)")
    p.add_argument("--interface", default="socketcan", help="python-can interface")
    p.add_argument("--fast", action="store_true", help="as fast as possible")
    p.add_argument("--speed", type=float, default=1.0, help="time scale (2 = twice as fast)")
    return parser


class ClosedOutput(Exception):
    pass


def _stdout() -> IO[str]:
    if sys.stdout is None:              # started with stdout closed (>&-)
        raise ClosedOutput("standard output is closed")
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):
        return sys.stdout
    try:
        os.fstat(fd)
    except OSError:
        raise ClosedOutput("standard output is closed") from None
    sys.stdout.flush()
    raw = io.FileIO(fd, "w", closefd=False)
    return io.TextIOWrapper(io.BufferedWriter(raw, 1 << 16), encoding="utf-8",
                            write_through=False)


def _until(frames: Iterable[Frame | None], duration: float) -> Iterator[Frame | None]:
    if duration <= 0:
        yield from frames
        return
    end = time.time() + duration
    clock = time.time
    for frame in frames:
        if clock() >= end:
            return
        yield frame


def _open_live(args: argparse.Namespace, kernel_filters: list[dict[str, object]] | None = None
               ) -> LiveSource:
    return LiveSource(args.channel or "vcan0", args.interface, kernel_filters)


def cmd_dump(args: argparse.Namespace, decoder: FastDecoder, out: IO[str]) -> int:
    selection = Selection(decoder, args.filter, args.message, args.signal)
    if args.log:
        frames: Iterable[Frame | None] = read_log(args.log)
        dump(frames, decoder, selection, out, args.json, args.count, args.e2e,
             not args.no_errors)
        return 0
    with _open_live(args, selection.kernel_filters()) as source:
        try:
            dump(_until(source.frames(), args.duration), decoder, selection, out, args.json,
                 args.count, args.e2e, not args.no_errors)
        finally:
            _report_drops(source)
    return 0


def _report_drops(source: LiveSource) -> None:
    if source.kernel_drops:
        print(f"fwid-diag: the kernel dropped {source.kernel_drops} frames (receive buffer "
              f"{source.receive_buffer} bytes full)", file=sys.stderr)


def _emit_summary(snap: dict[str, object], decoder: FastDecoder, out: IO[str],
                  args: argparse.Namespace, tty: bool) -> None:
    if args.json:
        out.write(json.dumps(snap, separators=(",", ":")) + "\n")
    else:
        text = render_text(snap, decoder, not args.no_values)
        out.write(("\x1b[H\x1b[2J" + text + "\n") if tty else (text + "\n\n"))
    out.flush()


def cmd_summary(args: argparse.Namespace, decoder: FastDecoder, out: IO[str]) -> int:
    if args.bitrate <= 0 or args.interval <= 0:
        raise UsageError("--bitrate and --interval must be positive")
    summary = BusSummary(decoder, args.bitrate)
    if args.log:
        last = None
        for frame in read_log(args.log):
            summary.add(frame)
            last = frame.timestamp
        if last is None:
            raise LogError(f"{args.log}: no frames")
        _emit_summary(summary.snapshot(last), decoder, out, args, tty=False)
        return 0
    tty = not args.json and out.isatty()
    with _open_live(args) as source:
        summary.window_start = time.time()
        next_refresh = summary.window_start + args.interval
        clock = time.time
        try:
            for frame in _until(source.frames(idle=min(0.1, args.interval)), args.duration):
                if frame is not None:
                    summary.add(frame)
                    if frame.timestamp < next_refresh:
                        continue
                now = clock()
                if now >= next_refresh:
                    summary.kernel_drops = source.kernel_drops if source.socket else None
                    _emit_summary(summary.snapshot(now), decoder, out, args, tty)
                    next_refresh = max(next_refresh + args.interval, now + 0.5 * args.interval)
        finally:
            if args.duration > 0 and summary.window_frames:
                _emit_summary(summary.snapshot(clock()), decoder, out, args, tty)
    return 0


def cmd_record(args: argparse.Namespace, decoder: FastDecoder, out: IO[str]) -> int:
    if args.rotate_size < 0 or args.rotate_time < 0:
        raise UsageError("--rotate-size and --rotate-time must not be negative")
    path = Path(args.out)
    if not path.parent.is_dir():
        raise LogError(f"cannot write {path}: no directory {path.parent}")
    with _open_live(args) as source:
        recorder = RotatingRecorder(path, args.rotate_size, args.rotate_time)
        try:
            record(_until(source.frames(idle=0.2), args.duration), recorder, args.count)
        finally:
            recorder.close()
            _report_drops(source)
            print(f"fwid-diag: recorded {recorder.frames} frames to "
                  f"{', '.join(str(p) for p in recorder.paths)}", file=sys.stderr)
    return 0


def cmd_replay(args: argparse.Namespace, decoder: FastDecoder, out: IO[str]) -> int:
    if args.speed <= 0:
        raise UsageError("--speed must be positive")
    if args.log != "-" and not Path(args.log).is_file():
        raise LogError(f"cannot read log {args.log}: no such file")
    with _open_live(args) as source:
        sender = Sender(source)
        sent = replay(read_log(args.log), sender, args.fast, args.speed)
    print(f"fwid-diag: replayed {sent} frames onto {source.channel}"
          + (f" ({sender.failed} not sent: transmit queue full)" if sender.failed else ""),
          file=sys.stderr)
    return 0 if not sender.failed else EXIT_FAILURE


def _contract(path: str | None) -> Contract:
    """The contract from ``--dbc`` (or the project's), or a one-line UsageError: a missing
    file, one cantools cannot parse, or a DBC without the contract's E2E layout."""
    if path is None:
        return Contract()
    if not Path(path).is_file():
        raise UsageError(f"--dbc {path}: no such file")
    try:
        return Contract(path)
    except Exception as error:      # cantools' parse errors, the contract's ValueError/KeyError
        text = " ".join(str(error).split())[:160] or type(error).__name__
        raise UsageError(f"--dbc {path}: not a DBC with the bus contract "
                         f"(CRC8/ALIVE_COUNTER, cycle times): {text}") from None


def _keys(directory: str | None) -> dict[str, bytes] | None:
    """Both directions' keys from ``--key-dir``, or a one-line UsageError."""
    if directory is None:
        return None
    try:
        return load_key_ring(Path(directory)).keys
    except ConfigError as error:
        raise UsageError(f"--key-dir: {error}") from None


COMMANDS = {"dump": cmd_dump, "summary": cmd_summary, "record": cmd_record,
            "replay": cmd_replay}


def _terminate(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    # python-can logs its own line before raising (e.g. "Could not access SocketCAN device");
    # we report the error once, ourselves.
    logging.getLogger("can").addHandler(logging.NullHandler())
    previous = signal.getsignal(signal.SIGTERM)
    try:
        signal.signal(signal.SIGTERM, _terminate)
    except ValueError:          # not the main thread
        previous = None
    # ASC dates have no zone: one zone (UTC) for reading and writing them, whatever TZ says
    zone = os.environ.get("TZ")
    os.environ["TZ"] = "UTC"
    time.tzset()
    out: IO[str] | None = None
    try:
        out = _stdout()
        decoder = FastDecoder(_contract(args.dbc), _keys(args.key_dir))
        return COMMANDS[args.command](args, decoder, out)
    except ClosedOutput as error:
        print(f"fwid-diag: {error}", file=sys.stderr)
        return EXIT_FAILURE
    except KeyboardInterrupt:
        return 0
    except BrokenPipeError:
        # The reader went away (| head): end quietly, and keep Python from complaining at exit.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except (FilterError, UsageError) as error:
        print(f"fwid-diag: {error}", file=sys.stderr)
        return EXIT_USAGE
    except (SourceError, LogError, ReplayError) as error:
        print(f"fwid-diag: {error}", file=sys.stderr)
        return EXIT_FAILURE
    except OSError as error:
        print(f"fwid-diag: {error.strerror or error}", file=sys.stderr)
        return EXIT_FAILURE
    finally:
        if out is not None:
            with contextlib.suppress(BrokenPipeError, ValueError, OSError):
                out.flush()
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
        if zone is None:
            os.environ.pop("TZ", None)
        else:
            os.environ["TZ"] = zone
        time.tzset()


if __name__ == "__main__":
    sys.exit(main())
