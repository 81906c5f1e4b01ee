# FMVSS 126 sine with dwell: 0.7 Hz, 0.5 s dwell at the third-quarter peak, entry 80 km/h,
# coasting (REFERENCES.md). amplitude_factor x the 0.3 g angle A; 6.5 here, the series'
# (`fwid-offline fmvss126`, offline/fmvss126.py) runs 1.5A in 0.5A steps to max(6.5A, 270 deg),
# capped at 300 deg. after_time 2 s: the scoring needs COS + 1.75 s.
kind: sine_with_dwell
description: FMVSS 126 sine with dwell
entry_speed_kph: 80.0
direction: left
settle_time: 2.0
throttle: release
amplitude_factor: 6.5
max_amplitude_deg: 300.0
frequency_hz: 0.7
dwell_time: 0.5
after_time: 2.0
run_time: 8.0
