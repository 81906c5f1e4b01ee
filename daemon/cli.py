"""``fwid-daemon``: the stability controller daemon on a CAN interface."""

from __future__ import annotations

import argparse
import logging
import signal
import sys
from dataclasses import replace
from pathlib import Path

from fwid.config.kernels import log_kernel
from fwid.config.keys import add_security_options, load_node_security
from fwid.config.loader import ConfigError, exit_on_config_error
from fwid.config.startup import add_log_level_option, setup_logging
from fwid.config.vehicle import CONFIG_DIR, load_vehicle


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="fwid-daemon",
        description="Integrated lateral-stability and rollover-prevention controller: reads the "
                    "chassis CAN bus, runs estimation, supervisor and MPC, writes motor torques.")
    parser.add_argument("--channel", help="CAN channel (default: daemon.yaml bus.channel)")
    parser.add_argument("--interface", help="python-can interface (default: daemon.yaml)")
    parser.add_argument("--config", type=Path, default=CONFIG_DIR / "daemon.yaml",
                        help="daemon settings (loop, inputs, safety, bus)")
    parser.add_argument("--controller-config", type=Path, default=CONFIG_DIR / "controller.yaml",
                        help="controller tuning (supervisor, MPC)")
    parser.add_argument("--vehicle", type=Path, default=CONFIG_DIR / "vehicle.yaml",
                        help="vehicle description")
    add_security_options(parser)
    parser.add_argument("--rate", type=float, help="override loop.rate_hz (10-1000 Hz)")
    parser.add_argument("--mode", choices=["active", "passive"],
                        help="override the controller tuning's mode (passive = the driver's "
                             "request split equally, the baseline)")
    add_log_level_option(parser)
    return parser.parse_args(argv)



def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    setup_logging(args.log_level, background=True)   # the loop never waits for stderr
    # Imports after argument parsing keep --help fast.
    from fwid.daemon.core.controller import StabilityController
    from fwid.daemon.core.tuning import OperatingMode, load_tuning
    from fwid.daemon.service import DaemonService
    from fwid.daemon.settings import (
        check_bus,
        load_daemon_settings,
        torque_limit_problem,
        torque_rate_problem,
    )
    from fwid.daemon.solver_clock import (
        clock_read_cost,
        clock_warning,
        osqp_times_its_iterations,
    )
    from fwid.daemon.tick import ControlTick

    try:
        settings = load_daemon_settings(args.config)
        vehicle = load_vehicle(args.vehicle)
        tuning = load_tuning(args.controller_config)
        if args.rate is not None:
            if not 10.0 <= args.rate <= 1000.0:
                raise ConfigError(f"--rate: {args.rate} Hz is outside 10..1000 Hz")
            settings = replace(settings, loop=replace(settings.loop, rate_hz=args.rate))
        if args.channel is not None:
            settings = replace(settings, bus=replace(settings.bus, channel=args.channel))
        if args.interface is not None:
            settings = replace(settings, bus=replace(settings.bus, interface=args.interface))
        bus = settings.bus
        problem = check_bus(bus.interface, bus.channel)
        if problem:
            raise ConfigError(f"--interface/--channel: {problem}")
        problem = torque_limit_problem(settings, vehicle.motor.peak_torque)
        if problem:
            raise ConfigError(f"{args.config}: {problem} ({args.vehicle})")
        problem = torque_rate_problem(tuning.mpc.torque_rate_max, settings)
        if problem:
            raise ConfigError(f"{args.controller_config}: {problem} ({args.config})")
        security = load_node_security("STAB_CTRL", args.key_dir, args.state_dir)
    except ConfigError as error:
        exit_on_config_error(error)
    if args.mode is not None:
        tuning = replace(tuning, mode=OperatingMode(args.mode))
    controller = StabilityController(vehicle, tuning)   # compiles the kernels, if asked
    log = logging.getLogger("fwid.daemon")
    log_kernel(log, controller.kernel, controller.kernel_unavailable)
    warning = clock_warning(clock_read_cost(), osqp_times_its_iterations())
    if warning is not None:
        log.warning(warning)
    control = ControlTick(settings, vehicle, controller, security=security)
    service = DaemonService(control, channel=settings.bus.channel,
                            interface=settings.bus.interface)
    signal.signal(signal.SIGTERM, lambda *_: service.request_stop())
    signal.signal(signal.SIGINT, lambda *_: service.request_stop())
    return service.run()


if __name__ == "__main__":
    sys.exit(main())
