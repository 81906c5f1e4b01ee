"""``fwid-plant``: the vehicle emulator as a CAN node on a python-can bus."""

from __future__ import annotations

import argparse
import gc
import json
import logging
import os
import signal
import sys
from pathlib import Path

from fwid.config.kernels import log_kernel
from fwid.config.keys import add_security_options, load_node_security
from fwid.config.loader import ConfigError, exit_on_config_error
from fwid.config.startup import add_log_level_option, setup_logging
from fwid.config.vehicle import CONFIG_DIR, load_vehicle

COMMAND_ID = 0x100   # MOTOR_TORQUE_CMD: the only frame the plant's kernel filter lets through


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="fwid-plant",
        description="Four-wheel-independent-drive SUV emulator: sends sensor and ground-truth "
                    "frames, applies motor torque commands, drives a test manoeuvre.")
    parser.add_argument("--channel", default="vcan0", help="CAN channel (default vcan0)")
    parser.add_argument("--interface", default="socketcan", help="python-can interface")
    parser.add_argument("--config", type=Path, default=CONFIG_DIR / "plant.yaml",
                        help="plant settings (integration, sensors, mismatch)")
    parser.add_argument("--vehicle", type=Path, default=CONFIG_DIR / "vehicle.yaml")
    parser.add_argument("--manoeuvre", default="straight_line",
                        help="manoeuvre name in config/manoeuvres or a YAML path")
    parser.add_argument("--speed-kph", type=float, help="entry speed, km/h")
    parser.add_argument("--direction", choices=["left", "right"], default="left")
    parser.add_argument("--duration", type=float, help="stop after this many seconds")
    parser.add_argument("--seed", type=int, default=0, help="sensor-noise seed")
    parser.add_argument("--summary", type=Path, metavar="JSON",
                        help="write the run's ground-truth figures (max LTR, wheel lift, ...) "
                             "to this file at exit")
    add_security_options(parser)
    parser.add_argument("--realtime-priority", type=int, default=0, metavar="N",
                        help="SCHED_FIFO priority 1-99 for the plant loop (0: default scheduler)")
    add_log_level_option(parser)
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    setup_logging(args.log_level)
    from fwid.dbc.canbus import open_bus
    from fwid.plant_emulator.endpoint import PlantEndpoint
    from fwid.plant_emulator.node import PlantNode
    from fwid.plant_emulator.plant import Plant
    from fwid.plant_emulator.reference import load_scaled_manoeuvre
    from fwid.plant_emulator.settings import load_plant_settings

    try:
        vehicle = load_vehicle(args.vehicle)
        settings = load_plant_settings(args.config)
        manoeuvre = load_scaled_manoeuvre(args.manoeuvre, vehicle, settings,
                                          entry_speed_kph=args.speed_kph,
                                          direction=args.direction)
        security = load_node_security("VEHICLE", args.key_dir, args.state_dir)
    except ConfigError as error:
        exit_on_config_error(error)
    # Compiles the body's step (seconds on a cold cache) before the bus opens: frames queued
    # meanwhile would all arrive at the loop's first step (a burst of forged ones, a lockout).
    plant = Plant(vehicle, settings, manoeuvre, seed=args.seed)
    log_kernel(logging.getLogger("fwid.plant"), plant.body.kernel, plant.body.kernel_unavailable)
    try:
        bus = open_bus(args.channel, args.interface, receive_ids=(COMMAND_ID,))
    except OSError as exc:
        print(f"fwid-plant: cannot open CAN channel {args.channel}: {exc}", file=sys.stderr)
        return 69  # EX_UNAVAILABLE
    if args.realtime_priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.realtime_priority))
        except OSError as exc:
            logging.getLogger("fwid.plant").warning(
                "SCHED_FIFO priority %d not permitted: %s", args.realtime_priority, exc.strerror)
    node = PlantNode(PlantEndpoint(plant, security=security), bus, duration=args.duration)
    # Start-up objects (numpy, cantools, the DBC) go to the permanent generation: a full
    # collection over them stalls the loop ~100 ms in user-mode Linux (seen as frame gaps).
    gc.collect()
    gc.freeze()
    signal.signal(signal.SIGTERM, lambda *_: node.request_stop())
    signal.signal(signal.SIGINT, lambda *_: node.request_stop())
    try:
        return node.run()
    finally:
        bus.shutdown()
        if args.summary is not None:
            endpoint = node.endpoint
            figures = {**plant.summary(),
                       "command_verdicts": {v.value: n for v, n in endpoint.verdicts.items()},
                       "motor_guard": vars(endpoint.guard.counts),
                       "resyncs": node.resyncs}   # times it fell behind real time
            args.summary.write_text(json.dumps(figures, indent=1))


if __name__ == "__main__":
    sys.exit(main())
