# The SUV of the paper (Table 1), in SI units, plus every value the paper leaves open.
# Keys whose unit is not SI carry the unit in their name. Sources: Table 1 of the paper
# (shared/seed), shared/PAPER-NOTES.md, shared/REFERENCES.md; "chosen" marks an engineering choice.
body:
  mass: 2402.0                 # kg, Table 1 (whole vehicle, sprung + unsprung)
  yaw_inertia: 3864.0          # kg m^2, Table 1
  roll_inertia: 3738.0         # kg m^2, Table 1 (printed "I_y"; it is Ix about the roll axis)
  cg_to_front_axle: 1.20       # m, Table 1 l_f
  cg_to_rear_axle: 1.46        # m, Table 1 l_r
  track_front: 1.56            # m, Table 1
  track_rear: 1.56             # m, Table 1
  cg_above_roll_axis: 0.538    # m, Table 1 h
  # Chosen: SUV double-wishbone front / multilink rear roll centres are typically 0.05-0.15 m
  # front and 0.10-0.25 m rear. With these the CoG stands 0.68 m above ground, a typical
  # mid-size SUV figure (static stability factor t/2h = 1.15).
  roll_centre_height_front: 0.10   # m, chosen
  roll_centre_height_rear: 0.20    # m, chosen
  width: 1.90                  # m, chosen: body width b for ISO 3888 lanes (track + tyre + body)

suspension:
  roll_stiffness_nm_per_deg: 2530.0   # Table 1 K (= 144,960 N m/rad)
  roll_damping_nms_per_deg: 180.0     # Table 1 C (= 10,313 N m s/rad)
  # Chosen: 55 % of the roll stiffness on the front axle (front-biased for understeer, typical).
  roll_stiffness_share_front: 0.55
  # Chosen: wheel rates for ~1.3 Hz front / 1.35 Hz rear ride frequency of the sprung corner mass;
  # the anti-roll bars make up the rest of each axle's roll stiffness.
  # How K and C are made up (the plant's corner suspensions, plant_emulator/suspension.py): per
  # axle, K_axle = share * K = (k_spring + 2 k_bar) t^2 / 2 and C_axle = share * C =
  # (c_damper + 2 c_bar) t^2 / 2, with k_bar, c_bar acting on the difference of the two corners'
  # travels (the bar, and the damping of its bushings and links, which the corner dampers alone
  # do not reach: they give 79 % of C). K and C are the body's roll stiffness and damping
  # relative to its wheels; the tyres (tyre_vertical_stiffness) add compliance in series.
  spring_rate_front: 38000.0    # N/m at the wheel
  spring_rate_rear: 34000.0     # N/m at the wheel
  heave_damping_front: 3500.0   # N s/m at the wheel, chosen: ~0.3 of critical in heave
  heave_damping_rear: 3200.0    # N s/m at the wheel, chosen
  tyre_vertical_stiffness: 280000.0   # N/m, chosen: typical 255/55R19 at 2.5 bar
  # Chosen: the tyre's own vertical damping, ~0.03 of critical on the unsprung mass (tyres
  # damp little; Pacejka 2006 ch. 9 rigid-ring figures are 100-500 N s/m).
  tyre_vertical_damping: 300.0        # N s/m
  # Chosen: wheel, tyre, brake and upright (~45 kg) plus an in-wheel motor (~31 kg, Protean,
  # REFERENCES.md): in-wheel motors make the unsprung masses large.
  unsprung_mass_front: 76.0     # kg per corner
  unsprung_mass_rear: 76.0      # kg per corner
  pitch_inertia: 4200.0         # kg m^2, chosen: ~ m (L/2)^2 x 0.85 for a mid-size SUV body
  anti_squat_dive: 0.0          # fraction of longitudinal transfer taken by links, chosen 0

tyre:
  # Pacejka, Tire and Vehicle Dynamics 2nd ed., Table A3.1 (205/60R15 91V), ISO signs, lambdas 1.
  # Rescaled for the SUV: FNOMIN raised from 4000 N to 6000 N (static loads are 5.8-6.5 kN), so
  # the normalised load dFz = (Fz - FNOMIN)/FNOMIN, and with it friction and stiffness per unit
  # load, sit where they sit on the passenger car at its own nominal load. Radii are those of a
  # 255/55R19 tyre. The shape and slip coefficients are unchanged.
  fnomin: 6000.0              # N, rescaled (Table A3.1: 4000 N)
  unloaded_radius: 0.37       # m, 255/55R19 (Table A3.1: 0.313 m)
  effective_radius: 0.36      # m, r of eq. (10) and (20): loaded rolling radius
  pcx1: 1.685
  pdx1: 1.210
  pdx2: -0.037
  pex1: 0.344
  pex2: 0.095
  pex3: -0.020
  pex4: 0.0
  pkx1: 21.51
  pkx2: -0.163
  pkx3: 0.245
  phx1: -0.002
  phx2: 0.002
  pvx1: 0.0
  pvx2: 0.0
  rbx1: 12.35
  rbx2: -10.77
  rcx1: 1.092
  rex1: 0.0
  rex2: 0.0
  rhx1: 0.007
  pcy1: 1.193
  pdy1: -0.990
  pdy2: 0.145
  pdy3: -11.23
  pey1: -1.003
  pey2: -0.537
  pey3: -0.083
  pey4: -4.787
  pky1: -14.95
  pky2: 2.130
  pky3: -0.028
  phy1: 0.003
  phy2: -0.001
  pvy1: 0.045
  pvy2: -0.024
  pvy3: -0.532
  pvy4: 0.039
  rby1: 6.461
  rby2: 4.196
  rby3: -0.015
  rcy1: 1.081
  rey1: 0.0
  rey2: 0.0
  rhy1: 0.009
  rvy1: 0.053
  rvy2: -0.073
  rvy3: 0.517
  rvy4: 35.44
  rvy5: 1.9
  rvy6: -10.71
  # Chosen: relaxation lengths of a passenger/SUV tyre (Pacejka ch. 7: sigma ~ 0.3-0.6 m);
  # they keep slip well defined at low speed and at standstill.
  relaxation_length_x: 0.25   # m
  relaxation_length_y: 0.50   # m
  rolling_resistance: 0.012   # -, chosen: SUV tyre on asphalt (0.010-0.015)

motor:
  # Protean in-wheel motor (REFERENCES.md): about 1000 N m peak and 75 kW per wheel.
  peak_torque: 1000.0         # N m per wheel, motoring and regenerating
  peak_power: 75000.0         # W per wheel
  time_constant: 0.020        # s, first-order torque lag (REFERENCES.md: 10-50 ms)
  wheel_spin_inertia: 1.8     # kg m^2, chosen: 19" wheel + tyre ~1.3 plus motor rotor ~0.5

driveline:
  steering_ratio: 16.0        # handwheel angle / road-wheel angle, chosen: typical SUV
  drag_area: 1.05             # m^2, Cd x A, chosen: 0.37 x 2.85 m^2 for a mid-size SUV
  air_density: 1.2            # kg/m^3, ISO 2533 at 20 degC
  # Driver pedal mapping: full accelerator asks this total drive force, full brake this
  # total braking force (all of it through the in-wheel motors, regeneratively).
  max_drive_force: 8000.0     # N, chosen: ~0.34 g, below 4 x motor peak / radius
  max_brake_force: 10000.0    # N, chosen: ~0.42 g regenerative (motor limit ~11 kN)

road_friction: 1.0            # mu the controller assumes (dry asphalt)
