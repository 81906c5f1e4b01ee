#!/usr/bin/env python3
"""The measurement `scripts/with-vcan --check` runs inside the route it checks.

Standard library only (any python3). Prints key=value lines:
    started=<time.time() at start>   the host's boot time is this minus its launch time
    syscall_us=<microseconds per os.getppid()>   best of 5 runs of CALLS/5 calls
    cpus=<CPUs this process may run on>
    vcan0=ok | vcan0=error:<why>     a CAN frame sent on one can-raw socket, read on another
Exits 0 if vcan0 works, else 1.
"""

from __future__ import annotations

import os
import socket
import struct
import sys
import time

STARTED = time.time()
CALLS = 10000
CHANNEL = "vcan0"


def syscall_cost_us(calls: int = CALLS, runs: int = 5) -> float:
    per_run = calls // runs
    best = float("inf")
    getppid = os.getppid
    for _ in range(runs):
        start = time.perf_counter()
        for _ in range(per_run):
            getppid()
        best = min(best, time.perf_counter() - start)
    return best / per_run * 1e6


def vcan_roundtrip(channel: str = CHANNEL) -> str:
    frame = struct.pack("=IB3x8s", 0x7AB, 8, b"with-vca")
    try:
        with socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW) as rx, \
                socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW) as tx:
            rx.bind((channel,))
            tx.bind((channel,))
            rx.settimeout(2.0)
            tx.send(frame)
            got = rx.recv(16)
    except OSError as error:
        return f"error:{error.strerror or error}".replace(" ", "_")
    return "ok" if got == frame else "error:frame_garbled"


def main() -> int:
    cost = syscall_cost_us()
    vcan = vcan_roundtrip()
    print(f"started={STARTED:.3f}")
    print(f"syscall_us={cost:.1f}")
    print(f"cpus={len(os.sched_getaffinity(0))}")
    print(f"{CHANNEL}={vcan}")
    return 0 if vcan == "ok" else 1


if __name__ == "__main__":
    sys.exit(main())
