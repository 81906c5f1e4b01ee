# Straight-line acceleration from rest, full accelerator, 12 s.
kind: straight_line
description: Straight-line acceleration from rest
entry_speed_kph: 0.0
settle_time: 0.5
throttle: full
pedal: 1.0
run_time: 12.0
