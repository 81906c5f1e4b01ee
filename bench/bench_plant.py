"""Benchmark (not a test): the plant's offline real-time factor at a 1 ms step on one core.

Runs the 65 km/h fishhook and a straight line at 100 km/h in lockstep (passive command every
10 ms, sensor and truth signals read every 10 ms as the node would), timing each 1 ms step.

    taskset -c 0 python bench/bench_plant.py
"""

from __future__ import annotations

import statistics
import time

from fwid.config.vehicle import load_vehicle
from fwid.dbc.enums import CommandState
from fwid.plant_emulator.plant import Plant
from fwid.plant_emulator.reference import load_scaled_manoeuvre
from fwid.plant_emulator.settings import load_plant_settings


def bench(name: str, speed: float, seconds: float) -> None:
    vehicle, settings = load_vehicle(), load_plant_settings()
    plant = Plant(vehicle, settings,
                  load_scaled_manoeuvre(name, vehicle, settings, entry_speed_kph=speed))
    step_times = []
    start, cpu_start = time.perf_counter(), time.process_time()
    while plant.time < seconds - 1e-9:
        plant.apply_motor_commands(plant.driver_request_torques(), CommandState.PASSIVE)
        for _ in range(10):
            t0 = time.perf_counter()
            plant.step(0.001)
            step_times.append(time.perf_counter() - t0)
        plant.sensor_signals()
        plant.truth_signals()
    wall = time.perf_counter() - start
    cpu = time.process_time() - cpu_start
    step_times.sort()
    p99 = step_times[int(0.99 * len(step_times))]
    print(f"{name:>12} {speed:5.0f} km/h: {seconds:.0f} s simulated in {wall:.2f} s wall, "
          f"real-time factor {seconds / wall:5.1f}x (CPU time: {seconds / cpu:5.1f}x); "
          f"1 ms step median {1e6 * statistics.median(step_times):.1f} us, "
          f"p99 {1e6 * p99:.1f} us")


if __name__ == "__main__":
    bench("fishhook", 65.0, 10.0)
    bench("straight_line", 100.0, 10.0)
