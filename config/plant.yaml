# Plant emulator settings (schema: plant_emulator/settings.py). SI units unless the key says not.
# The vehicle itself is config/vehicle.yaml; this file says how the plant integrates, times
# out, measures, and (mismatch) where it deliberately differs from the controller's vehicle.

# Semi-implicit (symplectic) Euler at 1 ms; the relaxation-length slip states are integrated
# implicitly (unconditionally stable). Stiffest explicit mode: wheel spin against the relaxed
# longitudinal tyre spring, ~30-45 Hz, omega*h <= 0.3 at 1 ms (stability limit 2); wheel hop
# on the tyre's vertical stiffness, ~11 Hz, omega*h ~ 0.07 (plant_emulator/suspension.py).
integration_step: 0.001
driver_step: 0.01              # s, the driver model acts at 100 Hz (human-like, and cheap)
# The body's integration step (tyres, wheels, suspension): "python" runs its source as it is
# (the reference), "compiled" the same source compiled by Numba (config/kernels.py), the same
# motion bit for bit (tests/plant_emulator/test_body_kernel.py). Where it cannot be compiled
# the source runs and the plant says so.
kernel: compiled
# No valid MOTOR_TORQUE_CMD for this long: the inverters fall back to the driver's request
# split equally, ramping at fallback_ramp_rate (comma body firmware: 100 ms; REFERENCES.md).
command_timeout: 0.100
fallback_ramp_rate: 5000.0     # N m/s per motor, chosen: 1000 N m in 0.2 s
brake_fade_speed: 0.5          # m/s: regenerative braking fades to zero at standstill, chosen
rollover_tilt: 0.70            # rad of body roll relative to the road counted as rolled over
                               # (40 deg: the CoG is then close to over the outer wheels, 50 deg)

low_speed_tyre:
  fade_speed: 1.0              # m/s, damping fades out by cosine up to this speed, chosen
  # ~0.5 of critical for the wheel inertia on the relaxed longitudinal spring (C_kappa/sigma):
  longitudinal_damping: 2500.0
  lateral_damping: 3000.0

geometry:
  # Chosen: body length 4.70 m with the 2.66 m wheelbase (mid-size SUV). For cone strikes.
  front_overhang: 0.95
  rear_overhang: 1.09

sensors:
  # 1-sigma white noise and constant bias per signal, SI units (rad, rad/s, m, m/s^2, N m).
  # Chosen from typical automotive MEMS IMU / Hall wheel-speed / inverter figures.
  noise:
    WHEEL_SPEED_FL: 0.02
    WHEEL_SPEED_FR: 0.02
    WHEEL_SPEED_RL: 0.02
    WHEEL_SPEED_RR: 0.02
    TORQUE_FB_FL: 2.0
    TORQUE_FB_FR: 2.0
    TORQUE_FB_RL: 2.0
    TORQUE_FB_RR: 2.0
    SUSP_DISP_FL: 0.0003
    SUSP_DISP_FR: 0.0003
    SUSP_DISP_RL: 0.0003
    SUSP_DISP_RR: 0.0003
    YAW_RATE: 0.002            # ~0.1 deg/s
    LAT_ACCEL: 0.05
    LONG_ACCEL: 0.05
    ROLL_RATE: 0.002
    STEER_WHEEL_ANGLE: 0.001
    STEER_WHEEL_RATE: 0.01
  bias:
    YAW_RATE: 0.0
    LAT_ACCEL: 0.0
    LONG_ACCEL: 0.0
    ROLL_RATE: 0.0

mismatch:
  mass_scale: 1.0                        # total mass and body inertias (unsprung unchanged)
  cg_height_offset: 0.0                  # m added to the CoG height above the roll axis
  friction_scale: 1.0                    # times vehicle.road_friction = the plant's lambda_mu
  tyre_cornering_stiffness_scale: 1.0    # lambda_Kya of MF 5.2
  tyre_longitudinal_stiffness_scale: 1.0 # lambda_Kxk of MF 5.2
  sensor_noise_scale: 1.0
  motor_lag_scale: 1.0
  motor_torque_limit_scale: 1.0          # times vehicle.motor.peak_torque (a derated inverter)
  motor_power_limit_scale: 1.0           # times vehicle.motor.peak_power
  yaw_rate_bias: 0.0                     # rad/s, added to sensors.bias (the controller's not told)
  roll_rate_bias: 0.0                    # rad/s
  lat_accel_bias: 0.0                    # m/s^2
  steer_angle_bias: 0.0                  # rad of handwheel angle
