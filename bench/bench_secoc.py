"""Benchmark (not a test): what authentication costs per frame (contract version 2).

Per call, timed one by one with perf_counter_ns over 20,000 calls (median and p99; the timer
itself costs about 0.05-0.1 us here): the truncated AES-128-CMAC alone, the receiver's verify
(MAC + freshness window) of an authentic and of a forged frame, the contract checker on a
secured frame against a classic one of version 1's kind (CRC + counter + ranges only), and the
encoder with and without signing. The daemon verifies six secured frames and signs one per
10 ms tick; the plant verifies one and signs six.

    taskset -c 0 .venv/bin/python bench/bench_secoc.py
"""

from __future__ import annotations

import os
import platform
import statistics
import time
from collections.abc import Callable

from fwid.config.keys import published_key_ring, published_signers, published_verifiers
from fwid.dbc.contract import Contract, FrameChecker, FrameEncoder
from fwid.dbc.secoc import Authenticator, Verifier

CALLS = 20_000


def timed(work: Callable[[int], object], calls: int = CALLS) -> tuple[float, float]:
    """(median, p99) in microseconds of ``work(i)``."""
    samples = []
    clock = time.perf_counter_ns
    for i in range(calls):
        start = clock()
        work(i)
        samples.append(clock() - start)
    samples.sort()
    return statistics.median(samples) / 1e3, samples[int(0.99 * len(samples))] / 1e3


def main() -> int:
    contract = Contract()
    keys = published_key_ring().keys
    imu = contract.messages["IMU"]
    values = {s.name: 0.0 for s in imu.data_signals}
    status_values = {s.name: 0.0 for s in contract.messages["CTRL_STATUS"].data_signals}
    authenticator = Authenticator(keys["vehicle_to_ctrl"])
    pdu = bytes(8)

    encoder = FrameEncoder(contract, published_signers())
    secured = [encoder.encode("IMU", values)[1] for _ in range(CALLS)]
    classic = [encoder.encode("CTRL_STATUS", status_values)[1] for _ in range(CALLS)]
    forged = [bytes(f[:-1]) + bytes([f[-1] ^ 1]) for f in secured]

    def verifier_in_step() -> Verifier:
        verifier = Verifier(keys["vehicle_to_ctrl"], 10, 3.0)
        for k in range(4):                       # past the start-up synchronisation
            verifier.verify(imu.data_id, imu.cycle_time, secured[k], 0.01 * k)
        return verifier

    authentic_verifier = verifier_in_step()
    forged_verifier = verifier_in_step()
    checker = FrameChecker(contract, published_verifiers())
    for k in range(4):
        checker.check(imu.frame_id, secured[k], 0.01 * k)
    plain_checker = FrameChecker(contract)

    rows = [
        ("AES-128-CMAC/32 of one secured PDU (18 bytes)",
         timed(lambda i: authenticator.mac(imu.data_id, pdu, i))),
        ("Verifier.verify, authentic (MAC + window)",
         timed(lambda i: authentic_verifier.verify(imu.data_id, imu.cycle_time,
                                                   secured[4 + i % (CALLS - 4)], 1.0 + i),
               CALLS - 4)),
        ("Verifier.verify, forged (bad MAC)",
         timed(lambda i: forged_verifier.verify(imu.data_id, imu.cycle_time, forged[i], 1.0))),
        ("FrameChecker.check, secured IMU (v2, all checks)",
         timed(lambda i: checker.check(imu.frame_id, secured[4 + i % (CALLS - 4)], 1.0 + i),
               CALLS - 4)),
        ("FrameChecker.check, classic CTRL_STATUS (v1 kind)",
         timed(lambda i: plain_checker.check(0x200, classic[i]))),
        ("FrameEncoder.encode, secured IMU (signs)",
         timed(lambda i: encoder.encode("IMU", values))),
        ("FrameEncoder.encode, classic CTRL_STATUS",
         timed(lambda i: encoder.encode("CTRL_STATUS", status_values))),
    ]
    print(f"bench_secoc: {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f}; per call, {CALLS} calls")
    print(f"  {'':<52} {'median us':>10} {'p99 us':>8}")
    for name, (median, p99) in rows:
        print(f"  {name:<52} {median:>10.2f} {p99:>8.2f}")
    verify = rows[1][1][0]
    sign = rows[0][1][0]
    print(f"  daemon per 10 ms tick: 6 verifies + 1 MAC = {6 * verify + sign:.1f} us median "
          f"({(6 * verify + sign) / 100:.2f} % of the period)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
