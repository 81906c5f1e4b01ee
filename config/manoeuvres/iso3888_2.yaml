# ISO 3888-2 obstacle avoidance (severe lane change), lanes from vehicle.body.width; throttle
# released at the entry gate (coasting through); pure-pursuit path-following driver.
kind: lane_change
description: ISO 3888-2 obstacle avoidance
course: iso3888_2
entry_speed_kph: 60.0
direction: left
settle_time: 3.0
throttle: release
preview_time: 0.6
min_preview: 6.0
run_time: 15.0
