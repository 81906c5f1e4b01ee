"""``python -m fwid.rig.attacker``: an attacker with write access to the bus, for the HIL tests.

It knows everything public (the DBC: identifiers, data IDs, layout, CRC and counter rules) and
what it sniffs, but not the keys. Modes:

- ``spoof``: after a genuine frame of ``--message``, at once send a forged one with the alive
  counter one ahead and a valid CRC, the freshness value one ahead and the genuine frame's MAC
  (the best guess without the key), with signals from ``--set NAME=VALUE`` (DBC units);
  ``--every N``: after every N-th genuine frame (100 Hz / N).
- ``replay``: record genuine frames of ``--message`` and send them back verbatim, each
  ``--ages`` cycles old (one replay per genuine frame, in the order given).

``--after N`` waits for N genuine frames first: start the attacker before the run it attacks.

Prints one line at the end: ``attacker: sent N frames``.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from collections import deque

import can

from fwid.dbc.canbus import open_bus, send_frame
from fwid.dbc.contract import COUNTER_MODULO, Contract, MessageSpec
from fwid.dbc.crc8 import e2e_crc
from fwid.dbc.secoc import FRESHNESS_SIGNAL, MAC_SIGNAL, PDU_BYTES


def forge(contract: Contract, spec: MessageSpec, genuine: bytes,
          overrides: dict[str, float]) -> bytes:
    """A frame one step ahead of ``genuine`` with ``overrides`` (DBC units), valid by E2E."""
    message = contract.database.get_message_by_frame_id(spec.frame_id)
    values = dict(message.decode(genuine, decode_choices=False, scaling=True))
    values.update(overrides)
    values["ALIVE_COUNTER"] = (int(values["ALIVE_COUNTER"]) + 1) % COUNTER_MODULO
    if spec.secured:
        values[FRESHNESS_SIGNAL] = int(values[FRESHNESS_SIGNAL]) + 1
        values[MAC_SIGNAL] = int(values[MAC_SIGNAL])
    data = bytearray(message.encode(values, scaling=True, strict=False))
    data[0] = e2e_crc(spec.data_id, data[:spec.pdu_length])
    assert len(data) == spec.length and len(data[:PDU_BYTES]) == PDU_BYTES
    return bytes(data)


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="fwid-attacker", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("mode", choices=["spoof", "replay"])
    parser.add_argument("--channel", default="vcan0")
    parser.add_argument("--message", required=True, help="DBC message name")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="spoof: a signal's forged value in DBC units")
    parser.add_argument("--every", type=int, default=1, help="spoof after every N-th frame")
    parser.add_argument("--ages", default="1", help="replay: comma-separated ages in cycles")
    parser.add_argument("--after", type=int, default=0, metavar="N",
                        help="start only after N genuine frames (start the attacker before the "
                             "run: a Python start in user-mode Linux stalls the guest)")
    parser.add_argument("--duration", type=float, default=10.0,
                        help="seconds from the start of the attack, then stop")
    parser.add_argument("--stay", action="store_true",
                        help="after the attack, stay until SIGTERM (a process exit stalls the "
                             "user-mode Linux guest: leave it until the run is over)")
    parser.add_argument("--dry-run", action="store_true",
                        help="sniff and forge as usual but send nothing (the attacker's CPU "
                             "load without its frames, for comparison)")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    contract = Contract()
    spec = contract.messages[args.message]
    overrides = {k: float(v) for k, v in (item.split("=", 1) for item in args.set)}
    ages = [int(a) for a in args.ages.split(",")] if args.mode == "replay" else []
    bus = open_bus(args.channel, receive_ids=(spec.frame_id,))
    stop = False

    def request_stop(*_: object) -> None:
        nonlocal stop
        stop = True

    signal.signal(signal.SIGTERM, request_stop)
    history: deque[bytes] = deque(maxlen=max(ages, default=0) + 1)
    sent = seen = 0
    end: float | None = None
    print(f"attacker: {args.mode} {args.message} on {args.channel}", flush=True)
    try:
        while not stop and (end is None or time.monotonic() < end):
            message = bus.recv(timeout=0.1)
            if message is None or message.arbitration_id != spec.frame_id:
                continue
            genuine = bytes(message.data)
            seen += 1
            if seen == 1:
                # cantools builds its codecs on first use: do it now, not when the attack
                # starts (a lazy import reads the host's file system, which stalls the guest)
                forge(contract, spec, genuine, overrides)
            if seen <= args.after:
                continue
            if end is None:
                end = time.monotonic() + args.duration
            if args.mode == "spoof":
                if (seen - args.after) % args.every:
                    continue
                payload = forge(contract, spec, genuine, overrides)
            else:
                history.append(genuine)
                if not ages or len(history) < ages[0] + 1:
                    continue
                payload = history[-1 - ages.pop(0)]
            if not args.dry_run:
                send_frame(bus, spec.frame_id, payload, retry_budget=0.002)
                sent += 1
            if args.mode == "replay" and not ages:
                break
    except can.CanError as exc:
        print(f"attacker: {exc}", file=sys.stderr)
    finally:
        bus.shutdown()
        print(f"attacker: sent {sent} frames", flush=True)
    while args.stay and not stop:
        signal.pause()
    return 0


if __name__ == "__main__":
    sys.exit(main())
