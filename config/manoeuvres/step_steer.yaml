# Step steer (ISO 7401 style): handwheel to 60 deg at 500 deg/s, speed held, 6 s.
kind: step_steer
description: Step steer, 80 km/h, 60 deg
entry_speed_kph: 80.0
direction: left
settle_time: 2.0
throttle: hold
amplitude_deg: 60.0
steer_rate_dps: 500.0
run_time: 6.0
