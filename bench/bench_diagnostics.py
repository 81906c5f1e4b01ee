"""Benchmark (not a test): fwid-diag's decode throughput offline and whether it keeps up live.

Offline (anywhere): a 60 s HIL-like candump -L log made with FrameEncoder (11 messages at their
DBC cycles, 60,600 frames); frames/s of the decoder alone, of ``dump`` text and JSON lines
end to end (parse + decode + format + write), against cantools' decode_message and the
contract's FrameChecker; median of several runs on one core.

Live (needs vcan0, e.g. inside scripts/with-vcan): ``fwid-diag dump`` on vcan0 while
``cangen -n COUNT`` loads the bus, at about 4,000 frames/s (a full 500 kbit/s bus) and at
full speed (-g 0); frames received (lines written, probes excluded) against frames sent.

    taskset -c 0 .venv/bin/python bench/bench_diagnostics.py
    scripts/with-vcan -- .venv/bin/python bench/bench_diagnostics.py --live-only
"""

from __future__ import annotations

import argparse
import io
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

from fwid.config.keys import published_key_ring  # noqa: E402
from fwid.dbc.contract import Contract, FrameChecker  # noqa: E402
from fwid.diagnostics.decode import FastDecoder  # noqa: E402
from fwid.diagnostics.dump import dump  # noqa: E402
from fwid.diagnostics.filters import Selection  # noqa: E402
from fwid.diagnostics.logfile import candump_line, read_log  # noqa: E402
from fwid.diagnostics.synth import hil_frames  # noqa: E402

RUNS = 5


def median_rate(work, frames: int, runs: int = RUNS) -> float:
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        work()
        times.append(time.perf_counter() - start)
    return frames / statistics.median(times)


def offline(seconds: float) -> None:
    contract = Contract()
    keys = published_key_ring().keys
    frames = list(hil_frames(contract, seconds))
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "hil.log"
        log.write_text("".join(candump_line(f) for f in frames))
        n = len(frames)
        print(f"offline: {seconds:.0f} s HIL log, {n} frames, {len(contract.messages)} messages, "
              f"median of {RUNS} runs, load {os.getloadavg()[0]:.1f}")
        payloads = [(f.arbitration_id, f.data) for f in frames]

        def fast() -> None:
            decoder = FastDecoder(contract)
            for frame_id, data in payloads:
                decoder.decode(frame_id, data)

        def fast_keyed() -> None:
            decoder = FastDecoder(contract, keys)
            for frame in frames:
                decoder.decode(frame.arbitration_id, frame.data, False, "", frame.is_fd,
                               frame.timestamp)

        def checker() -> None:
            check = FrameChecker(contract)
            for frame_id, data in payloads:
                check.check(frame_id, data)

        def cantools() -> None:
            decode = contract.database.decode_message
            for frame_id, data in payloads:
                decode(frame_id, data)

        def pipeline(as_json: bool, with_keys: bool = False) -> None:
            decoder = FastDecoder(contract, keys if with_keys else None)
            out = io.StringIO()
            dump(read_log(str(log)), decoder, Selection(decoder), out, as_json)

        def parse_only() -> None:
            for _ in read_log(str(log)):
                pass

        rows = [
            ("FastDecoder.decode (verdict + all values)", median_rate(fast, n)),
            ("FastDecoder.decode with the keys (+ MAC, window)", median_rate(fast_keyed, n)),
            ("candump -L parse only", median_rate(parse_only, n)),
            ("dump text end to end (parse+decode+format)", median_rate(lambda: pipeline(False), n)),
            ("dump --json end to end", median_rate(lambda: pipeline(True), n)),
            ("dump text with the keys end to end", median_rate(lambda: pipeline(False, True),
                                                                 n)),
            ("dump --json with the keys end to end", median_rate(lambda: pipeline(True, True),
                                                                   n)),
            ("reference: cantools decode_message", median_rate(cantools, n, 3)),
            ("reference: dbc.contract.FrameChecker.check", median_rate(checker, n, 3)),
        ]
        for name, rate in rows:
            print(f"  {name:<50} {rate:>10,.0f} frames/s")
        start = time.perf_counter()
        with open(os.devnull, "w") as null:
            subprocess.run([sys.executable, "-m", "fwid.diagnostics.cli", "dump",
                            "--log", str(log)], stdout=null, check=True, cwd=ROOT)
        wall = time.perf_counter() - start
        print(f"  {'fwid-diag dump --log (process, incl. start)':<50} {n / wall:>10,.0f} "
              f"frames/s ({wall:.2f} s)")


def live(channel: str, count: int, gap_ms: float, ident: str, as_json: bool) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        out_path = Path(tmp) / "dump.out"
        with out_path.open("wb") as out:
            tool = subprocess.Popen([sys.executable, "-m", "fwid.diagnostics.cli", "dump",
                                     "--channel", channel, *(["--json"] if as_json else [])],
                                    stdout=out, cwd=ROOT)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:            # probe until it listens
            subprocess.run(["cansend", channel, "7F0#00"], check=True)
            time.sleep(0.3)
            if out_path.stat().st_size > 0:
                break
        probes_before = _lines(out_path)
        start = time.perf_counter()
        subprocess.run(["cangen", channel, "-g", str(gap_ms), "-I", ident, "-L", "8",
                        "-D", "i", "-n", str(count)], check=True)
        send_time = time.perf_counter() - start
        last, stable = -1, 0
        while stable < 3:                              # until the output stops growing
            time.sleep(0.3)
            now = out_path.stat().st_size
            stable = stable + 1 if now == last else 0
            last = now
        tool.send_signal(signal.SIGTERM)
        code = tool.wait(10)
        received = _lines(out_path) - probes_before
        print(f"  cangen -g {gap_ms:<5} -I {ident:<3}: sent {count} frames in {send_time:.2f} s "
              f"({count / send_time:,.0f} frames/s), fwid-diag dump{' --json' if as_json else ''}"
              f" received {received} ({100 * received / count:.2f} %), lost {count - received},"
              f" exit {code}")


def _lines(path: Path) -> int:
    with path.open("rb") as handle:
        return sum(1 for _ in handle)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="offline log length")
    parser.add_argument("--live-only", action="store_true")
    parser.add_argument("--offline-only", action="store_true")
    parser.add_argument("--channel", default="vcan0")
    parser.add_argument("--count", type=int, default=20000, help="frames per live run")
    parser.add_argument("--gaps", type=float, nargs="+", default=[0.25, 0.1],
                        help="cangen -g gaps in ms")
    args = parser.parse_args()
    if not args.live_only:
        offline(args.seconds)
    if args.offline_only:
        return
    if not Path(f"/sys/class/net/{args.channel}").exists():
        print(f"live: skipped, no {args.channel} (run inside scripts/with-vcan)")
        return
    print(f"live on {args.channel}: fwid-diag dump to a file while cangen loads the bus")
    # cangen's real rate for a gap depends on the timer (in user-mode Linux -g 0.25 gives only
    # ~2,300 frames/s): the printed rate is what was sent. 0x110 makes every frame a
    # WHEEL_SPEEDS frame (decoded, mostly bad_crc), the costliest line.
    for gap in args.gaps:
        live(args.channel, args.count, gap, "i", False)
        live(args.channel, args.count, gap, "110", False)
        live(args.channel, args.count, gap, "110", True)
    live(args.channel, args.count, 0, "i", False)         # as fast as cangen can


if __name__ == "__main__":
    main()
