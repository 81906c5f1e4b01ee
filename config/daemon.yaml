# The controller daemon's real-time loop, input validity rules and safety limiter.
loop:
  rate_hz: 100.0            # control tick rate; 100 Hz matches the 10 ms sensor frames
  realtime_priority: 0      # SCHED_FIFO priority (1-99); 0 keeps the default scheduler
  cpu_affinity: []          # CPUs to pin the loop to; empty = no pinning
  lock_memory: false        # mlockall(MCL_CURRENT | MCL_FUTURE) at start-up
  freeze_gc: true           # gc.freeze() after start-up, gc disabled in the loop, collected at idle
inputs:
  timeout_cycles: 10        # a message is stale after 10 DBC cycle times (opendbc's rule)
  error_threshold: 5        # up/down counter of contract failures invalidates at 5 (opendbc)
  recovery_hold: 0.5        # s every input must stay valid before leaving FAILSAFE/DEGRADED
safety:
  max_torque: 1000.0        # N m per wheel: the motor's peak (vehicle.yaml)
  max_torque_rate: 20000.0  # N m/s per wheel: 200 N m per 10 ms tick
  safe_command: driver_split  # what FAILSAFE ramps to: driver_split or zero_torque
  shutdown_ramp_time: 0.2   # s of ramping to the safe command on SIGTERM before exit
bus:
  interface: socketcan
  channel: vcan0
  send_retry_budget: 0.002  # s spent retrying a send that fails with ENOBUFS
  reconnect_backoff_min: 0.1  # s
  reconnect_backoff_max: 2.0  # s
diag_period: 0.1            # s, CTRL_DIAG period (DBC GenMsgCycleTime 100 ms)
