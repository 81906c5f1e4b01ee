# ISO 3888-1 double lane change at constant speed; pure-pursuit path-following driver.
kind: lane_change
description: ISO 3888-1 double lane change
course: iso3888_1
entry_speed_kph: 80.0
direction: left
settle_time: 3.0
throttle: hold
preview_time: 0.8
min_preview: 8.0
run_time: 20.0
