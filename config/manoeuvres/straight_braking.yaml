# Straight-line braking from 100 km/h with the full brake pedal to standstill.
kind: straight_line
description: Straight-line braking from 100 km/h
entry_speed_kph: 100.0
settle_time: 1.0
throttle: brake
pedal: 1.0
run_time: 20.0
