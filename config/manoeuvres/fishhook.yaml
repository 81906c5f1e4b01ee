# NHTSA fishhook with roll-rate feedback (REFERENCES.md): amplitude 6.5 x the 0.3 g handwheel
# angle of the slowly increasing steer test, 720 deg/s steer and countersteer; countersteer when
# the roll rate falls to 1.5 deg/s after its first peak; hold 3 s; return to zero (720 deg/s,
# chosen: the return rate is not in REFERENCES.md). Throttle released at the start of steer.
# Entry speed 65 km/h by default (the paper's case); runners override speed and direction.
kind: fishhook
description: NHTSA fishhook (roll-rate feedback)
entry_speed_kph: 65.0
direction: left
settle_time: 2.0
throttle: release
amplitude_factor: 6.5
steer_rate_dps: 720.0
countersteer_roll_rate_dps: 1.5
hold_time: 3.0
return_rate_dps: 720.0
after_time: 2.0
run_time: 15.0
