# The sign-off campaign of issue 15: 1,000 cases, everything varied together.
# `fwid-offline campaign robustness_1000 --workers N`; ids cross manoeuvre x speed x direction x
# road friction x sample (10 speeds x 2 directions x 2 frictions x 25 samples).
name: robustness_1000
seed: 20261215
samples: 25
time_limit_s: 300.0
manoeuvres:
  - name: fishhook
    speeds_kph: [50.0, 55.0, 60.0, 65.0, 70.0]
  - name: iso3888_2
    speeds_kph: [40.0, 45.0, 50.0, 55.0, 60.0]
directions: [left, right]
parameters:
  friction_scale: {dist: grid, values: [1.0, 0.7]}                 # road mu / the controller's 1.0
  mass_scale: {dist: uniform, low: 0.95, high: 1.2}                # driver only .. fully laden
  cg_height_offset: {dist: normal, mean: 0.0, std: 0.05, low: -0.1, high: 0.15}   # m, roof load
  tyre_cornering_stiffness_scale: {dist: uniform, low: 0.85, high: 1.15}  # wear, pressure, make
  tyre_longitudinal_stiffness_scale: {dist: uniform, low: 0.85, high: 1.15}
  sensor_noise_scale: {dist: uniform, low: 0.5, high: 3.0}
  yaw_rate_bias: {dist: normal, mean: 0.0, std: 0.005, low: -0.015, high: 0.015}   # rad/s
  roll_rate_bias: {dist: normal, mean: 0.0, std: 0.005, low: -0.015, high: 0.015}  # rad/s
  lat_accel_bias: {dist: normal, mean: 0.0, std: 0.1, low: -0.3, high: 0.3}        # m/s^2
  steer_angle_bias: {dist: normal, mean: 0.0, std: 0.01, low: -0.03, high: 0.03}   # rad
  motor_lag_scale: {dist: uniform, low: 0.5, high: 2.0}
  motor_torque_limit_scale: {dist: uniform, low: 0.7, high: 1.0}   # a derated inverter
  motor_power_limit_scale: {dist: uniform, low: 0.7, high: 1.0}
  tick_delay: {dist: uniform, low: 0.0005, high: 0.005}            # s, sensor burst to tick
  tick_jitter: {dist: uniform, low: 0.0, high: 0.003}              # s
  frame_loss: {dist: uniform, low: 0.0, high: 0.02}                # either way
record:
  modes: [active]
  summary: false
