# A robustness campaign (issue 15): `fwid-offline campaign robustness_smoke`.
# Every parameter is a plant mismatch the controller is not told about (offline/campaign/spec.py
# lists them and their bounds); case ids cross manoeuvre x speed x direction x grid x sample.
name: robustness_smoke
seed: 20261215
samples: 5                       # random draws per grid point
time_limit_s: 300.0              # wall seconds per case; past it the case is a timeout
manoeuvres:
  - name: fishhook
    speeds_kph: [50.0, 65.0]
  - name: iso3888_2
    speeds_kph: [45.0]
directions: [left, right]
parameters:
  friction_scale: {dist: grid, values: [1.0, 0.7]}          # road mu / the controller's 1.0
  mass_scale: {dist: uniform, low: 0.95, high: 1.2}
  cg_height_offset: {dist: normal, mean: 0.0, std: 0.05, low: -0.1, high: 0.15}   # m
  tyre_cornering_stiffness_scale: {dist: uniform, low: 0.85, high: 1.15}
  tyre_longitudinal_stiffness_scale: {dist: fixed, value: 1.0}
  sensor_noise_scale: {dist: uniform, low: 0.5, high: 3.0}
  motor_lag_scale: {dist: uniform, low: 0.5, high: 2.0}
  tick_delay: {dist: uniform, low: 0.0005, high: 0.005}     # s, sensor frames to control tick
record:
  modes: [active]
  summary: false
