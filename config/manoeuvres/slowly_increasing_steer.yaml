# NHTSA slowly increasing steer: the characterisation that gives A, the 0.3 g handwheel angle, for
# the fishhook amplitude and the FMVSS 126 series. 50 mph (80 km/h), handwheel ramped at
# 13.5 deg/s, speed held, until 0.55 g or 270 deg (REFERENCES.md).
kind: slowly_increasing_steer
description: NHTSA slowly increasing steer, 80 km/h, 13.5 deg/s
entry_speed_kph: 80.0
direction: left
settle_time: 3.0
throttle: hold
steer_rate_dps: 13.5
end_lat_accel_g: 0.55
max_amplitude_deg: 270.0
run_time: 25.0
after_time: 0.0
