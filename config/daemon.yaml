# The controller daemon's real-time loop, input validity rules and safety limiter.
loop:
  rate_hz: 100.0            # control tick rate; 100 Hz matches the 10 ms sensor frames
  # fixed: absolute deadlines, the socket drained at each tick (sensor age up to one period).
  # sensor_sync: tick as soon as sync_message arrives (lowest sensor-to-command latency); if it
  # does not come within sync_timeout periods after the deadline, tick anyway. Measured over
  # vcan0 in user-mode Linux, 60 s at 100 Hz (bench/bench_daemon_loop.py): latency from the
  # burst's last frame p50 2.4 / p99 3.6 ms synced against 5.3 / 10.0 ms fixed, 2 overruns
  # against 11. Use fixed for rates above the sensor rate (e.g. 500 Hz).
  schedule: sensor_sync
  sync_message: DRIVER      # the last vehicle frame of the plant's 10 ms burst
  sync_timeout: 0.5         # periods
  # SCHED_FIFO priority (1-99; 0 keeps the default scheduler). Needs root or LimitRTPRIO; where
  # it is not permitted the daemon logs one line and runs on the default scheduler. Measured in
  # user-mode Linux (one CPU shared with the plant and candump): 12 overruns in 613 ticks at
  # priority 50 against 87 in 576 without.
  realtime_priority: 40
  cpu_affinity: []          # CPUs to pin the loop to; empty = no pinning
  lock_memory: false        # mlockall(MCL_CURRENT | MCL_FUTURE) at start-up
  freeze_gc: true           # gc.freeze() after start-up, gc disabled in the loop, collected at idle
inputs:
  timeout_cycles: 10        # a message is stale after 10 DBC cycle times (opendbc's rule)
  error_threshold: 5        # up/down counter of contract failures invalidates at 5 (opendbc)
  recovery_hold: 0.5        # s every input must stay valid before leaving FAILSAFE/DEGRADED
safety:
  max_torque: 1000.0        # N m per wheel: the motor's peak (vehicle.yaml)
  max_torque_rate: 10000.0  # N m/s per wheel: 100 N m per 10 ms tick; controller.yaml
                            # mpc.torque_rate_max (the MPC's plan) may not exceed it
  safe_command: driver_split  # what FAILSAFE ramps to: driver_split or zero_torque
  shutdown_ramp_time: 0.2   # s of ramping to the safe command on SIGTERM before exit
bus:
  interface: socketcan
  channel: vcan0
  send_retry_budget: 0.002  # s spent retrying a send that fails with ENOBUFS
  reconnect_backoff_min: 0.1  # s
  reconnect_backoff_max: 2.0  # s
diag_period: 0.1            # s, CTRL_DIAG period (DBC GenMsgCycleTime 100 ms)
