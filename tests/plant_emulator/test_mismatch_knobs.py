"""The robustness knobs of issue 15 reach the plant part they perturb, with the right size."""

from __future__ import annotations

from dataclasses import replace

import pytest

from fwid.plant_emulator.motors import Motors
from fwid.plant_emulator.plant import Plant
from fwid.plant_emulator.sensors import Sensors
from fwid.plant_emulator.settings import Mismatch


def with_mismatch(settings, **knobs):
    return replace(settings, mismatch=Mismatch(**knobs))


@pytest.mark.parametrize(("knob", "signal"), [
    ("yaw_rate_bias", "YAW_RATE"), ("roll_rate_bias", "ROLL_RATE"),
    ("lat_accel_bias", "LAT_ACCEL"), ("steer_angle_bias", "STEER_WHEEL_ANGLE")])
def test_a_bias_knob_offsets_its_signal_on_top_of_the_configured_bias(settings, knob, signal):
    configured = replace(settings.sensors, bias={**settings.sensors.bias, signal: 0.03})
    sensors = Sensors(replace(with_mismatch(settings, sensor_noise_scale=0.0, **{knob: -0.1}),
                              sensors=configured), seed=1)
    assert sensors.measure(signal, 0.5) == pytest.approx(0.5 + 0.03 - 0.1)
    others = [s for s in ("YAW_RATE", "ROLL_RATE", "LAT_ACCEL", "STEER_WHEEL_ANGLE") if s != signal]
    for other in others:
        expected = 0.5 + settings.sensors.bias.get(other, 0.0)
        assert sensors.measure(other, 0.5) == pytest.approx(expected)


def test_the_motor_limit_knobs_scale_the_torque_and_power_caps(vehicle, settings):
    motor = vehicle.motor
    motors = Motors(motor, settings.integration_step, torque_scale=0.5, power_scale=0.25)
    assert motors.limit(1e5, 0.0) == pytest.approx(0.5 * motor.peak_torque)
    assert motors.limit(-1e5, 0.0) == pytest.approx(-0.5 * motor.peak_torque)
    fast = 4.0 * motor.peak_power / motor.peak_torque      # rad/s: far into the power limit
    assert motors.limit(1e5, fast) == pytest.approx(0.25 * motor.peak_power / fast)
    assert motors.limit(-1e5, -fast) == pytest.approx(-0.25 * motor.peak_power / fast)


def test_the_plant_builds_its_motors_and_sensors_from_the_knobs(vehicle, settings):
    plant = Plant(vehicle, with_mismatch(settings, motor_torque_limit_scale=0.7,
                                         motor_power_limit_scale=0.6, yaw_rate_bias=0.02))
    assert plant.motors.peak_torque == pytest.approx(0.7 * vehicle.motor.peak_torque)
    assert plant.motors.peak_power == pytest.approx(0.6 * vehicle.motor.peak_power)
    assert plant.sensors.bias["YAW_RATE"] == pytest.approx(
        settings.sensors.bias.get("YAW_RATE", 0.0) + 0.02)
