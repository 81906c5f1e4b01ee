# Constant-radius ramp (ISO 4138 style): 40 m circle, speed raised slowly by 0.1 m/s^2.
kind: constant_radius
description: Constant radius 40 m, slow speed ramp
entry_speed_kph: 20.0
direction: left
settle_time: 8.0
throttle: hold
radius: 40.0
speed_ramp: 0.1
run_time: 90.0
