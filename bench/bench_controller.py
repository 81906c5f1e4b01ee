"""Benchmark of the control core on a recorded fishhook (prints figures; not a timed test).

1. Records a 65 km/h fishhook closed loop with the plant emulator (the controller in the loop),
   keeping the measurement snapshots.
2. Replays them through a fresh StabilityController with a perf_counter timer, each tick as
   the daemon runs it (the garbage collector off inside the tick, its young generation
   collected between ticks; before, a collection could land in a timed tick): full tick time
   and its breakdown (estimation, LTR prediction + supervisor, linearisation + QP values, OSQP
   update + solve), p50 / p99 / max; once per kernel (``kernel``: the Python source, the
   reference, and the same compiled by Numba), alternated ``--rounds`` times in this one run,
   with their ratio.
3. Solves every recorded QP again, outside the tick, with OSQP (as the controller sets it up,
   warm-started along the recording) and with DAQP (dense active-set, the family of the paper's
   CVXGEN route; benchmark-only dependency) and prints their time ratio; and the ratio of
   OSQP's stage inside the tick to DAQP outside it.
``--scaling`` also prints the tick against the prediction horizon (0.5, 1, 2, 4 x its steps),
the MPC horizon and the control horizon (the configured kernel); ``--ltr-study`` runs the
closed loop with the soft LTR constraint at several weights.

    python bench/bench_controller.py [--speed-kph 65] [--rounds 2] [--scaling] [--ltr-study]
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import time

import numpy as np

from fwid.config.kernels import Kernel
from fwid.config.vehicle import load_vehicle
from fwid.daemon.core.controller import StabilityController
from fwid.daemon.core.measurements import WHEELS, Measurements
from fwid.daemon.core.mpc import ModelPredictiveController
from fwid.daemon.core.tuning import ControllerTuning, load_tuning
from fwid.daemon.core.vehicle_model import VehicleModel
from fwid.plant_emulator.plant import Plant
from fwid.plant_emulator.reference import load_scaled_manoeuvre
from fwid.plant_emulator.settings import load_plant_settings


def to_measurements(time_s: float, s: dict[str, dict[str, float]]) -> Measurements:
    def quad(msg: str, prefix: str) -> tuple[float, float, float, float]:
        v = [s[msg][f"{prefix}{w}"] for w in WHEELS]
        return (v[0], v[1], v[2], v[3])

    return Measurements(
        time=time_s, wheel_speeds=quad("WHEEL_SPEEDS", "WHEEL_SPEED_"),
        motor_torques=quad("MOTOR_TORQUE_FB", "TORQUE_FB_"),
        suspension_displacements=quad("SUSPENSION_DISP", "SUSP_DISP_"),
        yaw_rate=s["IMU"]["YAW_RATE"], lateral_accel=s["IMU"]["LAT_ACCEL"],
        longitudinal_accel=s["IMU"]["LONG_ACCEL"], roll_rate=s["IMU"]["ROLL_RATE"],
        steering_wheel_angle=s["STEERING"]["STEER_WHEEL_ANGLE"],
        steering_wheel_rate=s["STEERING"]["STEER_WHEEL_RATE"],
        accel_pedal=s["DRIVER"]["ACCEL_PEDAL"], brake_pedal=s["DRIVER"]["BRAKE_PEDAL"],
        enable_request=s["DRIVER"]["CTRL_ENABLE_REQ"] > 0.5)


def closed_loop(tuning: ControllerTuning, speed_kph: float, dt: float = 0.01):
    vehicle = load_vehicle()
    settings = load_plant_settings()
    manoeuvre = load_scaled_manoeuvre("fishhook", vehicle, settings, entry_speed_kph=speed_kph)
    plant = Plant(vehicle, settings, manoeuvre, seed=1)
    controller = StabilityController(vehicle, tuning)
    recording, iterations = [], []
    while not plant.finished():
        plant.step(dt)
        m = to_measurements(plant.time, plant.sensor_signals())
        recording.append(m)
        commands, status = controller.step(m)
        iterations.append(status.solver_iterations)
        plant.apply_motor_commands(commands.torques, commands.state)
    return recording, plant.summary(), iterations


def percentiles(values: list[float]) -> str:
    a = np.asarray(values) * 1e3
    p50, p99 = np.percentile(a, 50), np.percentile(a, 99)
    return f"p50 {p50:7.3f}  p99 {p99:7.3f}  max {a.max():7.3f} ms"


def replay(recording: list[Measurements], tuning: ControllerTuning):
    """The recording through a fresh controller, each tick timed as the daemon runs it: the
    garbage collector frozen and off inside the tick, its young generation collected between
    ticks (``daemon/realtime.py``), and the tick's QP copied after the clock stops."""
    controller = StabilityController(load_vehicle(), tuning, timer=time.perf_counter)
    qps = []
    ticks, stages, mpc_ticks = [], [], []
    gc.collect()
    gc.freeze()
    gc.disable()
    for m in recording:
        t0 = time.perf_counter()
        _, status = controller.step(m)
        ticks.append(time.perf_counter() - t0)
        stages.append(status.timings)
        if status.timings[3] > 0.0:
            mpc_ticks.append(len(stages) - 1)
            qps.append(tuple(a.copy() for a in controller.mpc.loaded))
        gc.collect(0)
    gc.enable()
    gc.unfreeze()
    return controller, ticks, stages, mpc_ticks, qps


def solvers_compared(tuning: ControllerTuning, qps, repeat: int = 3):
    """Every recorded QP solved again, in order, outside the tick by both solvers: OSQP
    (update + solve, each once, warm-started along the sequence as in the loop, set up as the
    controller sets it up) and DAQP (the dense matrices built before the clock starts, best of
    ``repeat``: every advantage to DAQP). Returns both times, the first-step force
    difference (N) and DAQP's failures."""
    import daqp

    mpc = ModelPredictiveController(VehicleModel(load_vehicle()), tuning.mpc)   # as at start
    osqp_times, daqp_times, disagreements, failures = [], [], [], 0
    gc.collect()
    for px, ax, q, lo, up in qps:
        t0 = time.perf_counter()
        mpc.solver.update(px, ax, q, lo, up)
        z = mpc.solver.solve()[2]
        osqp_times.append(time.perf_counter() - t0)
        mpc.loaded = (px, ax, q, lo, up)
        h, a = mpc.dense()
        sense = np.where(lo == up, 5, 0).astype(np.int32)
        lo_f, up_f = np.maximum(lo, -1e30), np.minimum(up, 1e30)
        best = np.inf
        for _ in range(repeat):
            t0 = time.perf_counter()
            x, _, exitflag, _ = daqp.solve(h, q, a, up_f, lo_f, sense)
            best = min(best, time.perf_counter() - t0)
        daqp_times.append(best)
        failures += exitflag < 1
        disagreements.append(float(np.max(np.abs(z[:4] - x[:4]))) * 1e3)
    return osqp_times, daqp_times, disagreements, failures


def ratio(a: list[float], b: list[float], q: float) -> float:
    return float(np.percentile(a, q) / np.percentile(b, q))


def with_kernel(tuning: ControllerTuning, kernel: Kernel) -> ControllerTuning:
    return dataclasses.replace(tuning, kernel=kernel)


STAGES = ("estimation", "prediction+supervisor", "linearisation+QP values", "OSQP update+solve")


def print_replay(name: str, ticks: list[float], stages) -> None:
    print(f"{name}: full tick   {percentiles(ticks)}")
    for k, stage in enumerate(STAGES):
        print(f"  {stage:24s} {percentiles([s[k] for s in stages if s[3] > 0.0])}")


def kernels_compared(recording: list[Measurements], tuning: ControllerTuning, rounds: int):
    """Both kernels, alternated; the figures of the last round, the ratios over all rounds."""
    ticks: dict[Kernel, list[float]] = {k: [] for k in Kernel}
    last = {}
    for _ in range(rounds):
        for kernel in (Kernel.PYTHON, Kernel.COMPILED):
            last[kernel] = replay(recording, with_kernel(tuning, kernel))
            ticks[kernel].extend(last[kernel][1])
    for kernel in (Kernel.PYTHON, Kernel.COMPILED):
        _, t, stages, _, _ = last[kernel]
        print_replay(f"kernel {kernel.value}", t, stages)
    python, compiled = (np.asarray(ticks[k]) for k in (Kernel.PYTHON, Kernel.COMPILED))
    print(f"tick python / compiled over {rounds} alternated rounds: p50 "
          f"{np.percentile(python, 50) / np.percentile(compiled, 50):.2f}x, p99 "
          f"{np.percentile(python, 99) / np.percentile(compiled, 99):.2f}x")
    return last[tuning.kernel]


def scaling(recording: list[Measurements], tuning: ControllerTuning) -> None:
    """Tick time against the horizons (the recording replayed with each tuning)."""
    p, m = tuning.prediction, tuning.mpc
    rows = [(f"prediction {n} x {p.step * 1e3:.0f} ms", dataclasses.replace(
        tuning, prediction=dataclasses.replace(p, n_predict=n)))
        for n in (max(1, round(p.n_predict * f)) for f in (0.5, 1, 2, 4))]
    rows += [(f"MPC horizon {n} x {m.step * 1e3:.0f} ms", dataclasses.replace(
        tuning, mpc=dataclasses.replace(m, horizon=n, n_control=min(m.n_control, n))))
        for n in (max(2, round(m.horizon * f)) for f in (0.5, 1, 2, 4))]
    rows += [(f"control horizon {n}", dataclasses.replace(
        tuning, mpc=dataclasses.replace(m, n_control=n)))
        for n in sorted({max(1, m.n_control // 2), m.n_control, min(2 * m.n_control, m.horizon),
                         m.horizon})]
    print(f"tick against the horizons (kernel {tuning.kernel.value}; 65 km/h fishhook replayed):")
    for label, t in rows:
        _, ticks, stages, _, _ = replay(recording, t)
        qp = [s[3] for s in stages if s[3] > 0.0]
        print(f"  {label:28s} tick {percentiles(ticks)} | OSQP {percentiles(qp)}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speed-kph", type=float, default=65.0)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--scaling", action="store_true")
    parser.add_argument("--ltr-study", action="store_true")
    args = parser.parse_args()
    tuning = load_tuning()
    recording, summary, _ = closed_loop(tuning, args.speed_kph)
    print(f"fishhook {args.speed_kph:.0f} km/h closed loop: {len(recording)} ticks at 100 Hz, "
          f"peak |LTR| {summary['max_abs_ltr']:.3f}, two-wheel lift {summary['two_wheel_lift']}")
    _, ticks, stages, mpc_ticks, qps = kernels_compared(recording, tuning, args.rounds)
    print(f"configured kernel: {tuning.kernel.value}; ticks with MPC: "
          f"{len(mpc_ticks)} of {len(ticks)}")
    in_tick = [stages[i][3] for i in mpc_ticks]
    osqp, daqp, disagreement, failures = solvers_compared(tuning, qps)
    print(f"the recorded QPs again, outside the tick: OSQP update+solve {percentiles(osqp)}")
    print(f"                                          DAQP solve (dense) {percentiles(daqp)}  "
          f"failures {failures}")
    print(f"time ratio OSQP/DAQP on the same QPs, both outside the tick: p50 "
          f"{ratio(osqp, daqp, 50):.2f}, p99 {ratio(osqp, daqp, 99):.2f}")
    print(f"  OSQP's stage in the tick (its caches shared with the rest of the tick, the "
          f"result's checks and unpacking) against DAQP outside: p50 "
          f"{ratio(in_tick, daqp, 50):.2f}, p99 {ratio(in_tick, daqp, 99):.2f}")
    print(f"first-step force difference OSQP vs DAQP: p50 {np.percentile(disagreement, 50):.1f} "
          f"N, max {max(disagreement):.1f} N")
    if args.scaling:
        scaling(recording, tuning)
    if args.ltr_study:
        print("soft LTR constraint (closed loop):")
        for soft, weight in ((False, 0.0), (True, 10.0), (True, 100.0), (True, 1000.0)):
            mpc = dataclasses.replace(tuning.mpc, ltr_soft_constraint=soft,
                                      ltr_slack_weight=weight)
            _, s, iterations = closed_loop(dataclasses.replace(tuning, mpc=mpc), args.speed_kph)
            print(f"  soft={soft!s:5} weight {weight:7.1f}: peak |LTR| {s['max_abs_ltr']:.3f}, "
                  f"max roll {s['max_abs_roll_deg']:.2f} deg, iterations p99 "
                  f"{np.percentile(iterations, 99):.0f}")


if __name__ == "__main__":
    main()
