# Straight line at constant speed (the default for the CAN node): the driver holds speed.
kind: straight_line
description: Straight line, speed held
entry_speed_kph: 60.0
settle_time: 1.0
throttle: hold
run_time: 60.0
