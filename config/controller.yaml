# Controller tuning (schema: daemon/core/tuning.py). Equation numbers refer to the paper
# (shared/seed), read as shared/PAPER-NOTES.md says. "chosen" marks an engineering choice.

# passive: the driver's request split equally on the four wheels (the baseline every result is
# compared against; estimation, supervisor and LTR prediction still run and are reported).
# active: supervisor + MPC torque vectoring.
mode: active

# The LTR rollout (eq. 15) and the model's linearisation (eq. 23), the tick's model-heavy
# parts: "python" runs their source as it is (the reference), "compiled" the same source
# compiled by Numba (config/kernels.py), the same commands bit for bit
# (tests/daemon/core/test_kernels.py). Where it cannot be compiled (no executable memory, as
# under the systemd unit's MemoryDenyWriteExecute=) the source runs and the daemon says so.
kernel: compiled

estimation:
  # Wheel acceleration for eq. (20): first-order filtered derivative of the wheel speed. 20 ms
  # keeps the 0.05 rad/s DBC quantisation at 100 Hz below ~50 rad/s^2 of noise (x I_w = 90 N m).
  wheel_accel_filter_time: 0.02         # s, chosen
  suspension_rate_filter_time: 0.02     # s, chosen: damper-force term of eq. (21)
  # Roll from displacements (no drift, quantised) fused with the gyro roll rate (smooth,
  # biased): complementary filter crossover time constant.
  roll_fusion_time: 0.15                # s, chosen
  # Suspension invalid: roll rate integrated and pulled toward the steady roll of the measured
  # a_y (eq. 4 in steady state) with this time constant.
  roll_leak_time: 0.5                   # s, chosen (about half the roll period, 1.05 s)
  # vx: a_x integration (process) corrected by slip-compensated wheel speeds (measurement).
  vx_accel_noise: 0.5                   # m/s^2 per sqrt(Hz), chosen: accel noise + pitch/grade
  vx_wheel_noise: 0.15                  # m/s, chosen: quantisation 0.05 rad/s x 0.36 m + slip
  vx_innovation_gate: 1.5               # m/s, chosen: wheel speeds farther off are rejected
  # A wheel is trusted for vx only below this share of its adhesion peak (slip stays small and
  # is compensated by inverting the tyre curve) and while its acceleration agrees with a_x.
  vx_trust_utilisation: 0.6             # -, chosen
  vx_wheel_accel_gate: 3.0              # m/s^2, chosen: |omega_dot r - a_x| above -> spinning
  vx_coast_confidence_time: 2.0         # s, chosen: confidence falls to 0 after this coasting
  # Sideslip + friction: 2-state EKF (vy, mu), kinematic prediction, measured a_y vs the tyre
  # model's a_y as the measurement (after ref. [8] of the paper).
  vy_accel_noise: 0.4                   # m/s^2 per sqrt(Hz), chosen
  ay_noise: 0.6                         # m/s^2, chosen: sensor noise + model error
  mu_process_noise: 0.05                # 1/sqrt(s), chosen: lets mu move ~0.3 in 1 s if excited
  mu_min: 0.15                          # -, chosen: ice
  mu_max: 1.2                           # -, chosen: dry asphalt with margin
  # mu is only updated when d(a_y,model)/d(mu) exceeds this (m/s^2 per unit mu): below ~0.4 g
  # of lateral tyre use the tyres are linear and carry no information on mu.
  mu_excitation: 1.0                    # m/s^2, chosen
  # Second measurement of the same EKF: the yaw acceleration (filtered derivative of the gyro)
  # against eq. (3)'s M_z / I_z, the front/rear split of the axle forces that a_y alone leaves
  # open (daemon/core/estimation/lateral.py).
  yaw_accel_filter_time: 0.02           # s, chosen: 0.025 deg/s quantisation, 0.1 deg/s noise
  yaw_accel_noise: 0.5                  # rad/s^2, chosen: derivative noise + yaw-moment error
  mu_yaw_excitation: 1.0                # rad/s^2 per unit mu, chosen
  # The yaw rate the supervisor, the prediction and the MPC read: the gyro fused with eq. (3)'s
  # yaw acceleration M_z / I_z (complementary filter, this crossover). The gyro's 0.1 deg/s
  # noise, raw in the MPC's initial state against a yaw weight of 2500, was the largest share
  # of the commanded torques' tick-to-tick change (ISO 3888-2 45 km/h: 12.2 N m per tick with
  # the raw gyro, 6.3 with its noise off, 7.5 fused at 0.02 s; the model's yaw acceleration
  # carries the fast part, so no lag is added where the model is right; a yaw-moment error e
  # offsets the estimate by e x this time constant).
  yaw_rate_fusion_time: 0.02            # s, chosen

supervisor:
  min_speed: 3.0               # m/s, chosen: below it the commands are the passive split
  # Quadratic understeer coefficient C of eq. (8)-(9): delta = L a_y / vx^2 + C a_y^2.
  # The passive vehicle's own: its steady-state understeer (the plant's own steady-turn
  # balance, tests/plant_emulator/test_steady_state.py _steady_turn_reference) is delta - L a_y/vx^2
  # = K a_y with K a_y / a_y^2 ~ 0.00017-0.00025 rad s^4/m^2 for a_y 3-7 m/s^2 at 14-18 m/s.
  # More understeer than that and yaw tracking slows the car's response (0.0008, ~4x passive:
  # ISO 3888-2 yaw rate 0.36 vs passive 0.51 rad/s at the first gate). Less, and the car is
  # turned, and rolled, further than it turns itself in every steady corner: at 0.0001 (half)
  # the 80 km/h step steers at 50-100 deg/s reached max |LTR| 0.76-0.79, over LTR_max, where
  # the passive car stays at 0.70-0.76 (rollover prevention aims at the driver's wish capped
  # at LTR_max, and the wish was sharper than the car; fwid-offline step-steers). Grid against
  # 0.0001: no verdict changed; FMVSS 126 5A 1.94 / 1.93 -> 1.90 / 1.89 m.
  understeer_quad: 0.0002      # rad s^4 / m^2, chosen: the passive car's (0.00017-0.00025)
  # Eq. (12): rear slip angle where the blend toward the stable yaw rate starts / is complete
  # (typical dry-road sideslip limits 3-5 deg, REFERENCES.md).
  beta_act_deg: 3.0            # deg, chosen; also the LATERAL_STABILITY entry threshold
  beta_lim_deg: 6.0            # deg, chosen
  beta_exit_deg: 2.0           # deg, chosen: LATERAL_STABILITY exit (hysteresis)
  k_gamma_s: 0.85              # -, eq. (13), chosen inside (0, 1)
  # Rollover prevention. LTR = 1 at wheel lift; intervention at 0.7-0.9 (REFERENCES.md).
  ltr_max: 0.75                # -, eq. (16) cap on the desired LTR, chosen
  ltr_enter: 0.70              # -, predicted |LTR| entering ROLLOVER_PREVENTION, chosen
  ltr_exit: 0.50               # -, predicted |LTR| leaving it (hysteresis), chosen
  # Suspension invalid: roll and loads come from the IMU and the model only, so the LTR entry and
  # exit thresholds and LTR_max are lowered by this margin (more conservative).
  ltr_margin_no_suspension: 0.15   # -, chosen
  min_dwell: 0.30              # s, chosen: minimum time in a mode before leaving it (entering
                               # a higher-priority mode is immediate)
  # Lower modes wanted this long without a break before a mode is left. 0.05 s keeps the 70 km/h
  # fishhook in ROLLOVER_PREVENTION through its steering reversal (one tick out before): true
  # max |LTR| L/R 0.805/0.839 at 70/75 km/h against 0.814/0.863; but it also holds the FMVSS
  # 126 5A run back: lateral displacement 1.82 m < 1.83 m at BOS + 1.07 s (1.87 m at 0). Off.
  release_delay: 0.0           # s, chosen
  # Eq. (16): desired LTR reduced by k1 |phi - phi_s| + k2 |phi_dot - phi_dot_s|; 1 deg of roll
  # off its steady state costs 0.05 of LTR, 10 deg/s of roll rate costs 0.17. The roll rate
  # (20 deg/s through a fishhook reversal) is what carries the roll overshoot past the steady
  # state, so it is weighted harder than the roll offset (k2 0.29 -> 1.0: 65 km/h fishhook
  # true max |LTR| 0.813/0.820 -> 0.793/0.803 L/R with understeer_quad 0.0001).
  k1: 2.9                      # 1/rad, chosen
  k2: 1.0                      # s/rad, chosen
  # Eq. (18) targets the speed at which the yaw rate gives the a_y of LTR_max less the roll
  # cost (the driver's zero wish at a handwheel zero crossing no longer brakes the car), and
  # relaxes toward vx while the yaw rate passes zero (before: no cap at all for those ticks).
  tau: 0.2                     # s, eq. (18) speed-reference lag, chosen
  # Beyond the paper: in ROLLOVER_PREVENTION the eq. (19) yaw-rate reference is rate-limited
  # (from the previous reference, so it is also continuous at the mode entry). Eq. (19) flips
  # sign with the steering faster than the car's yaw rate does, so through a fishhook reversal
  # the MPC drove the car into the new turn (outer-wheel braking on the old side, 2.75-2.95 s)
  # and built the roll rate of the overshoot, with the motors saturated afterwards. The car's
  # own reversal is ~2.5 rad/s^2; at 2.0 the MPC holds it back instead. 65 km/h fishhook true
  # max |LTR| L/R: 0.793/0.803 unlimited, 0.763/0.775 at 3.0, 0.720/0.733 at 2.0, 0.706/0.744
  # at 1.5 (right side worsens below 2); ISO 3888-2 controlled pass 50.0 -> 50.3 km/h.
  # On the issue-12 plant (compliant tyres: 31 % more roll, roll damping ratio 0.19), with the
  # shared torque rate and mirrored tyres, L/R: 0.787/0.792 at 2.0, 0.760 (L) at 1.5,
  # 0.734/0.737 at 1.0, 0.740/0.740 at 0.5, 0.746 (L) at 0.25: the motors are saturated from
  # the reversal to the peak, so only a slower swing of the reference into the new turn lowers
  # the roll overshoot. With the rears trading too (mpc.rollover_rear_trade), dry fishhook L/R
  # at 65 / 72.5 / 75 km/h: 0.684/0.685, 0.745/0.741, 0.760/0.756 at 1.0; 0.676/0.675,
  # 0.729/0.729, 0.744/0.745 at 0.5 (FMVSS 126 5A 1.860/1.863 m, ISO 3888-2 unchanged; the
  # rear motors' counter-yaw moment holds the car where the reference's swing lets it go).
  rollover_yaw_ref_rate: 0.5   # rad/s^2, chosen
  # Leaving the mode, the reference returns to the new mode's at this rate (before: it jumped
  # at every exit). At 1.0 (the rate inside the mode) FMVSS 126 5A's true max |LTR| fell 0.728
  # -> 0.644 and the worst holds calmed, but the 65 km/h fishhook rose 0.745 -> 0.753, over
  # LTR_max (tests/offline/test_claims.py); at 4.0 it stays 0.744 / 0.747 (L/R).
  exit_yaw_ref_rate: 4.0       # rad/s^2, chosen
  # Beyond the paper: the measured a_y the references read (eq. 13, 14, 16, 17) is low-passed.
  # Raw, its noise reached the yaw reference through eq. (17)'s |a_y| bound and became torque
  # chatter: 65 km/h fishhook, RMS tick-to-tick torque change in the 3 s hold 36.6 -> 25.2 N m
  # at 0.05 s (true max |LTR| 0.735 either way; with weight_move 5: 17.0 -> 14.0 at 0.05 s,
  # 14.3 at 0.1 s).
  accel_filter_time: 0.05      # s, chosen
  # Beyond the paper: rollover prevention acts in proportion to the threat that started it.
  # Its share w of the references rises from 0 at ltr_enter to 1 at ltr_full_intervention of
  # the highest predicted |LTR| since the mode was entered: the yaw-rate reference is
  # w x eq. (19) + (1 - w) x eq. (9), rate-limited between exit_yaw_ref_rate (w = 0) and
  # rollover_yaw_ref_rate (w = 1), and eq. (18)'s speed target is w x its own. Entered on a
  # prediction just over the threshold (real-time ISO 3888-2 runs at 0.71-0.75 where lockstep
  # peaks at 0.67-0.72), the car was held back in full for 0.3-1.8 s and struck cones; the
  # fishhook (predicted 0.9-1.0 at entry) and the 60 deg step steer get the full references as
  # before. The peak, not the present prediction, sets w: the prediction starts from the car
  # the mode is holding back and so under-reports (a share that fell with it released the 60
  # deg step steer to 0.76 against 0.54). ISO 3888-2 dry, controlled: pass to 52.5 km/h (50 at
  # 1 x the references); fishhook 65 / 75 km/h left 0.711 / 0.777 (0.710 / 0.777).
  ltr_full_intervention: 0.80  # -, chosen
  # Beyond the paper: the MPC horizon's speed reference falls toward eq. (18)'s cap at no more
  # than rollover_speed_decel from the present speed, in proportion to the share below
  # rollover_speed_decel_share (the driver's eq. 10 braking is not bounded). Handed the cap at
  # every step, an entry with a share of 0.1 at a lane change's reversal (roll rate high,
  # allowed LTR near 0, target near -vx) braked all four motors at their limit: real-time ISO
  # 3888-2 lost 2.4-3.1 km/h more than lockstep (bench/bench_realtime_agreement.py). In the
  # fishhook hold the cap, 10 m/s below vx, fought the yaw rate for the inner motors (+1000 /
  # -950 N m swings at 3 Hz): with 3 m/s^2 (and eq. 17's yaw-rate bound) the dry fishhook holds'
  # median RMS torque step is 26.5 against 38.3 N m per tick. Proportional (3 m/s^2 x share)
  # ISO 3888-2 at 52.5 km/h strikes a cone; 2 m/s^2 costs the 70 km/h fishhook 0.016 of LTR.
  rollover_speed_decel: 3.0    # m/s^2, chosen
  rollover_speed_decel_share: 0.3   # -, chosen
  # Beyond the paper: that speed pull (eq. 18's target and the bounded deceleration) also
  # fades out with the present prediction, from full at ltr_exit + rollover_speed_release to
  # none at ltr_exit; the yaw-rate reference keeps the peak threat's share. Before, the mode
  # braked in full until the tick the prediction crossed ltr_exit (or its min_dwell ended):
  # real-time ISO 3888-2 at 52.5 km/h, whose prediction hovered at 0.50 for 0.37 s where
  # lockstep's crossed it, lost 8.5 against 6.9 km/h. Regression grid (fwid-offline grid): 0
  # verdicts changed, dry fishhook true max |LTR| within 0.002 to 82.5 km/h, FMVSS 126 5A 1.94 m
  # as before; speed loss ISO 3888-2 dry 50 / 52.5 / 55 km/h 5.2 / 6.9 / 8.7 -> 4.8 / 6.6 /
  # 8.2, FMVSS 126 6A 9.1 -> 7.8. At 0.2 52.5 km/h loses 5.9, at 0.3 it strikes a cone.
  rollover_speed_release: 0.1  # -, chosen

prediction:
  # Eq. (15): n_predict Euler steps of the nonlinear model; 25 x 20 ms = 0.5 s look-ahead,
  # about half the roll period, i.e. the roll overshoot after a fishhook reversal.
  n_predict: 25
  step: 0.02                   # s, stable for the lateral modes above min_speed
  # Driver steering: quadratic least-squares fit to the samples of the last window, evaluated
  # ahead with the fitted rate clamped to the handwheel's maximum and the quadratic term only
  # while it decelerates the handwheel (to the parabola's vertex), held constant after
  # steering_hold_after and clipped to the wheel's range (daemon/core/ltr_prediction.py).
  # Replayed on plant data (65 km/h fishhook, 50 km/h ISO 3888-2), an accelerating quadratic
  # gave single-tick sign flips of the predicted LTR at the ramp ends (fit bent by the corner).
  steering_fit_window: 0.16    # s, chosen: 16 samples at 100 Hz against the 0.1 deg quantisation
  steering_hold_after: 0.25    # s, chosen: a quadratic is not trusted further
  max_steering_wheel_angle_deg: 540.0   # deg, chosen: 1.5 turns
  max_steering_wheel_rate_deg_s: 1000.0 # deg/s, chosen: fast human handwheel rate (the NHTSA
                                        # fishhook steering robot ramps at 720 deg/s)
  # A spacing of two samples (their send times on the sender's grid, daemon/sender_clock.py)
  # over this multiple of the window's median spacing is a stall of the sender (on the HIL
  # rig: RT throttling, 50-80 ms once a second when the guest's real-time share is full; the
  # plant stops and catches up). While such a gap is inside the fit window the angle is
  # extrapolated at the sensor's own STEER_WHEEL_RATE instead of the fit (real-time ISO
  # 3888-2 at 45 km/h: predicted 0.704 right after a 49 + 27 ms stall against 0.668 in
  # lockstep).
  steering_stall_factor: 2.5   # -, chosen: delivery jitter (<= 9 ms in 10 ms) stays below it
  # A ramp's end restarts the fit window: an interval at most this share of the rate of the
  # one before, that one at least this fast, is the driver stopping the wheel (a quadratic
  # over the ramp and its plateau went on extrapolating the ramp for the window's length).
  steering_ramp_end_rate_deg_s: 100.0  # deg/s, chosen: 1 deg a 10 ms sample, 10x the noise
  steering_ramp_end_ratio: 0.25        # -, chosen

mpc:
  step: 0.02                   # s, eq. (23) Euler step Delta T, chosen (10-50 ms typical)
  horizon: 15                  # p of eq. (25): 0.3 s, chosen (10-20 typical)
  n_control: 5                 # control horizon of eq. (25)-(26); inputs held after it
  # Eq. (25) weights, squared; speed 0.5 m/s and yaw rate 0.02 rad/s cost the same (1).
  weight_speed: 4.0            # 1/(m/s)^2
  weight_yaw_rate: 2500.0      # 1/(rad/s)^2
  # Input term of eq. (25). 65 km/h fishhook, RMS tick-to-tick torque change in the 3 s hold
  # at -134 deg (instrumented lockstep run, a_y filter off): 36.6 N m at 0.5, 23.6 at 2, 17.0
  # at 5, true max |LTR| 0.735 / 0.737 / 0.740; but ISO 3888-2 (a_y filter on) fails at 45 km/h
  # with 5 (passive passes) and at 50 km/h with 2 (2 cones; passes with 0.5), so it stays.
  weight_move: 0.5             # 1/kN^2 per force increment
  # Small pull toward the driver's equal split so the four forces are unique (4 inputs track
  # 2 outputs) and torque vectoring is not used where it buys nothing.
  weight_driver_split: 0.05    # 1/kN^2
  # Eq. (26)'s force increment is this torque rate over one MPC step / r, and the controller
  # sends no faster, from what it sent: one rate limit for the plan and the commands, the same
  # as the daemon's safety limiter (daemon.yaml safety.max_torque_rate). Before, the MPC planned
  # 3 kN per 20 ms (1080 N m per tick) from its own unlimited command while the limiter sent
  # 200 N m per tick. Halved from 20000 (the regression grid, fwid-offline grid, 0 verdicts
  # changed): dry fishhook holds' RMS torque step 34.8 -> 29.3 N m per tick (median), content
  # above 2 Hz 93.5 -> 81.0 N m, sine with dwell 34.9 -> 29.9 (worst 109 -> 80), and no
  # figure of merit lost: dry fishhook true max |LTR| 0.736 -> 0.729 at 75 km/h, FMVSS 126 5A
  # 1.87 -> 1.94 m. (At 200 N m per tick a motor crossed from limit to limit in 10 ticks,
  # faster than the yaw and roll it aims at follow; that the swings overshot is our reading
  # of the traces, not a measured decomposition.) At 7500 the 75 km/h fishhook reaches 0.737,
  # at 5000 0.768 (over LTR_max) and ISO 3888-2 at 45 km/h on mu 0.5 strikes cones.
  torque_rate_max: 10000.0     # N m/s per wheel: 100 N m per 10 ms tick, 556 N per MPC step
  # Beyond the paper: the rate above is the full rate, in force while the driver steers
  # (reached at full_rate_steering_rate_deg of handwheel rate, linear from hold_torque_rate
  # with the handwheel still), for full_rate_after_entry after each entry into
  # ROLLOVER_PREVENTION (a motor crosses from limit to limit in 0.2 s), and rising with eq.
  # (12)'s slip weight k_beta; in a steady corner the torques move at hold_torque_rate
  # (daemon/core/torque_rate.py). Regression grid against one rate (fwid-offline grid):
  # see the README, "The torque rate scheduled".
  hold_torque_rate: 1000.0     # N m/s per wheel: 10 N m per tick
  full_rate_steering_rate_deg: 200.0   # deg/s of handwheel
  full_rate_after_entry: 0.2   # s
  adhesion_margin: 0.95        # -, the friction ellipse bound is this share of the peak
  # Beyond the paper: in ROLLOVER_PREVENTION the front wheels' bound is margin x their
  # longitudinal peak, not the friction ellipse at their present lateral force. Driven or
  # braked past the ellipse a front tyre gives up lateral force (combined slip): understeer,
  # the lever that lowers a_y and the roll moment, and the MPC's model has it (dFy/dFx). (The
  # rears: rollover_rear_trade, below.) Dry fishhook true
  # max |LTR| (left) at 65 / 70 / 75 / 80 km/h: 0.744 / 0.814 / 0.863 / 0.882 with the ellipse,
  # 0.741 / 0.783 / 0.824 / 0.861 with braking past it only, 0.710 / 0.743 / 0.777 / 0.808 with
  # both ways (fwid-offline run fishhook --speed-kph V).
  rollover_front_trade: true
  # Beyond the paper: the rears the same while the rear slip angle is below beta_lim_deg (eq.
  # 12's sliding limit). The lever that lowers the roll moment at the limit is the yaw moment,
  # and the loaded outer rear, held to its ellipse at the lateral force it carries,
  # gave the least of it (bench/fishhook_torque_patterns.py: every motor at its limit against
  # the yaw reached 0.73 at 75 km/h where the controller reached 0.78). Dry fishhook true max
  # |LTR| L/R at 65 / 72.5 / 75 / 80 km/h: 0.713 / 0.769 / 0.780 / 0.808 with the rears'
  # ellipse, 0.684 / 0.745 / 0.760 / 0.796 traded; max |sideslip| 4.3 deg (4.0). Past the
  # sliding limit beta_lim_deg they keep the ellipse (at beta_act_deg the trade never came in
  # where it mattered: the loaded rear works at 3-6 deg of slip in the fishhook's holds).
  rollover_rear_trade: true
  # Beyond the paper: soft constraint |LTR| <= LTR_max over the horizon (linearised eq. 15 plus
  # the geometric part), slack weighted quadratically. Measured on the 65 km/h fishhook with the
  # plant (bench/bench_controller.py --ltr-study): peak true LTR 0.786 without it, 0.786 / 0.785
  # / 0.835 with slack weights 10 / 100 / 1000, while OSQP's p99 iterations rise from 50 to
  # 60 / 200 / 200 (= max_iter: inaccurate solves and plan-shift fallbacks). Within a 0.3 s
  # horizon the wheel forces barely move the roll (the supervisor's eq. 16-19 references do the
  # work), so it is off.
  ltr_soft_constraint: false
  ltr_slack_weight: 100.0      # 1/LTR^2, used when the soft constraint is on
  plan_max_age: 5              # MPC steps a previous plan may be shifted on solver failure
  solver:                      # OSQP settings
    max_iter: 200
    eps_abs: 0.0001
    eps_rel: 0.0001
    rho: 0.1
    check_termination: 10
