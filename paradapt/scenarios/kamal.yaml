# Default scenario of the Kamal-ol-molk cable robot (paper section IV-A).
# Units are SI. Every key is documented in paradapt/scenario.py; override any
# of them with `paradapt run --set KEY=VALUE` (dotted keys for sections).
robot: kamal
controller: theorem1          # theorem1 | remark1 | nominal | pd | theorem1_friction | remark1_friction | nominal_friction
gains: default                # a preset below, by name
duration_s: 20.0
rate_hz: 1000.0
seed: 0
backend: sim
tracker: ideal                # ideal (noisy point camera model) | vision (rendered pixels)
estimator: encoders           # X between camera frames: zoh (hold) | encoders (propagate) | encoders_fit (corrected, blended)
trajectory:
  kind: figure_eight          # figure_eight (40) | circle | min_jerk | sinusoids
initial_error:                # initial estimate = NOMINAL value * (1 + error): an extra offset from
  c: 0.0                      # what the user knows (the estimates start at the nominal values)
  d: 0.0
  m: 0.0
as_built:                     # the simulated robot's deviation from its description (docs/simulation/robot-as-built.md)
  mode: drawn                 # drawn: true = nominal * (1 + U(-tol, tol)) per seed | exact: `deviation` | none: truth = nominal
  kinematic: 0.02             # c, d: +/- 2 % (43 / 36 mm: frame build and the pulleys' cable exit points)
  dynamic: 0.10               # m: +/- 10 % (marker, fasteners, the cables' own mass carried)
  anchors_mm: 0.0             # described robots only
  attachments_mm: 0.0         # described robots only
  deviation: {}               # exact mode: parameter -> true/nominal - 1, e.g. {c: 0.06, d: -0.05}
projection:                   # projection boxes, centred on the robot's NOMINAL parameters
  kinematic: 0.15             # c, d in nominal * (1 -/+ 0.15) (2.16, 1.8 m: [1.836, 2.484], [1.53, 2.07] m)
  dynamic: 0.3                # m in nominal * (1 -/+ 0.3) (0.25 kg: [0.175, 0.325] kg)
  zero_halfwidth: 0.0         # box +/- this (SI unit of the parameter) where the nominal is 0 (none here)
effort:
  u_min: 2.0                  # N, lower tension bound of Remark 4
  u_max: 80.0                 # N, upper tension bound of Remark 4
  mu1: 0.9                    # weight of the low-tension end (29)
  mu2: 0.1                    # weight of the high-tension end (29)
  limit_lo: 2.0               # N, final saturation: never below u_min, cables stay taut
  limit_hi: 80.0              # N, final saturation (drive rating 80 N)
sensors:
  camera_rate_hz: 100.0
  camera_noise_m: 1.0e-4      # standard deviation per axis, m
  camera_latency_s: 0.0
  camera_latency_jitter_s: 0.0 # s, uniform extra delay per frame (frames stay in order)
  camera_dropout: 0.0         # probability a frame is lost
  encoder_ppr: 30000          # pulses per revolution (x4 quadrature)
  drum_radius_m: 0.03
  velocity_noise: 0.0         # m/s, the velocity sensor Remark 1 assumes
  home_lengths: measured      # measured: true + N(0, home_error_m) per cable | nominal: from the nominal model | exact
  home_error_m: 1.0e-3        # m, standard deviation of each cable's measured home length (tape, 1 mm)
safety:
  max_error_m: 0.25           # m, tracking error on a position axis that faults the run
  max_error_rad: 0.5          # rad, the same on an orientation axis (none on this robot)
  start_tolerance_m: 0.01     # m, first camera frame against the homing pose
  start_tolerance_rad: 0.05   # rad, the same on an orientation axis
  saturated_cycles: 1000      # sustained clipping/infeasibility count before a safe stop (0: off)
  camera_stale_s: 0.05
  encoder_stale_cycles: 3
  hold: 2.0                   # N, holding pretension of the safe stop
  max_condition: 50.0         # largest cond(estimated J^T) before a safe stop ((40), box edges: 1.2-1.5)
  workspace_margin: 0.1       # m, workspace box = frame minus this margin
adaptation:                   # where the paper's Lyapunov argument does not hold (docs: paper/gains.md)
  on_saturation: freeze       # freeze: hold the estimates in a cycle whose tensions were clipped or
                              # infeasible; integrate: adapt as printed (the paper)
  hold_after_clip_s: 1.0      # s, with freeze: keep holding this long after the last such cycle
  leakage_per_s: 0.0          # 1/s, sigma-modification toward the nominal values (0 = off)
startup:                      # docs: paper/gains.md, "Start-up"
  mode: smooth                # smooth: as below; paper: initial estimates, reference released at once
  identify_kinematics: true   # kinematic estimates from the camera and the measured lengths at home
  hold_s: 0.5                 # s, regulation at X_d(0) with adaptation running
  ramp_s: 1.0                 # s, the reference's speed ramps from 0 to the trajectory's (time warp)
plant:                        # effects real robots have, all OFF here (values of the robot's hardware: kamal_lab.yaml;
                              # docs/simulation/plant-effects.md). Units at the cable: N, m, s
  cable_ea_n: 0.0             # N, axial stiffness EA per cable (stiffness EA/L); 0: rigid
  cable_damping_s: 0.0        # s, Kelvin-Voigt internal damping = this x EA/L
  cable_extra_length_m: 0.0   # m, cable from the drum to its first pulley (adds compliance)
  drum_inertia_kgm2: 0.0      # kg*m^2, winch and motor inertia at the drum (needs cable_ea_n > 0)
  drive_coulomb: 0.0          # N, Coulomb friction of the drive train, at the cable
  drive_viscous: 0.0          # N*s/m, viscous friction of the drive train, at the cable
  torque_bandwidth_hz: 0.0    # Hz, the drive's torque loop as a first-order lag; 0: none
  torque_step: 0.0            # N, torque command quantum; 0: none
  static_friction: 0.0        # N per task axis, at the end effector: -F_s sign(Xdot)
  friction_velocity: 1.0e-3   # m/s, width of the friction's sign smoothing (tanh)
  wrench:                     # external wrenches on the end effector, summed, from t_s on ([]: off)
    t_s: 0.0
    step: []                  # N per axis
    sinusoid: []              # N per axis, amplitude
    frequency_hz: 1.0
    noise: []                 # N per axis, standard deviation of band-limited white noise
    bandwidth_hz: 5.0
  payload:                    # mass added to the end effector at t_s (0: none)
    t_s: 10.0
    mass_kg: 0.0
plant_substep_s: 5.0e-4       # plant integration step, s (velocity Verlet; finer when the stiffest cable needs it)
composite:                    # the composite corrective term for elastic cables (docs/paper/elastic-cables.md)
  gain_n_s_per_m: 0.0         # N*s/m, K_f of u += K_f (motor-side - kinematic cable-length rate); 0: off
  rate_bandwidth_hz: 100.0    # Hz, first-order filter of both rates (encoders differentiated; kinematic)
  kinematic_rate: reference   # reference: desired velocity through the estimated Jacobian | observer: X_d' + nu

gain_presets:
  # Shipped defaults: tuned in simulation (docs: paper/gains.md); gamma_k is 10x below the
  # paper's and rho 10x above it.
  default:
    theorem1: {K1: [10.0, 10.0], K2: [50.0, 50.0], delta: 100.0, rho: 1.0, Gamma: [2.0], gamma_k: [0.2, 0.2]}
    nominal:  {K1: [10.0, 10.0], K2: [50.0, 50.0], delta: 100.0, rho: 1.0, Gamma: [0.0], gamma_k: [0.0, 0.0]}
    remark1:  {K1: [10.0, 10.0], K2: [5.0, 5.0], delta: 100.0, rho: 0.0, Gamma: [5.0], gamma_k: [0.05, 0.05]}
    pd:       {K1: [10.0, 10.0], K2: [50.0, 50.0], delta: 100.0, rho: 0.0, Gamma: [0.0], gamma_k: [0.0, 0.0]}
  # The paper's (41): K1 = 10 I, K2 = 50 I, Gamma = 5, gamma_1 = gamma_2 = 2, rho = 0.1, epsilon = 0.01.
  paper:
    theorem1: {K1: [10.0, 10.0], K2: [50.0, 50.0], delta: 100.0, rho: 0.1, Gamma: [5.0], gamma_k: [2.0, 2.0]}
    nominal:  {K1: [10.0, 10.0], K2: [50.0, 50.0], delta: 100.0, rho: 0.1, Gamma: [0.0], gamma_k: [0.0, 0.0]}
    remark1:  {K1: [10.0, 10.0], K2: [5.0, 5.0], delta: 100.0, rho: 0.0, Gamma: [5.0], gamma_k: [2.0, 2.0]}
    pd:       {K1: [10.0, 10.0], K2: [50.0, 50.0], delta: 100.0, rho: 0.0, Gamma: [0.0], gamma_k: [0.0, 0.0]}
friction:                     # the terms of the *_friction laws (theorem1_friction ...; docs/paper/friction.md)
  drive: true                 # Coulomb + viscous friction of each actuator's drive train
  inertia: false              # the drive's inertia reflected to each cable (J/r^2 of the drum)
  static: false               # Remark 2's static friction F_s sign(X') per task axis
  rate: desired               # desired: the reference's rate through the estimated Jacobian | observer: X'_d + nu
  width: 2.0e-3               # m/s, epsilon of the actuators' smoothed sign tanh(v/epsilon)
  static_width: 2.0e-3        # m/s, epsilon of the task axes' smoothed sign
  coulomb_nominal: 0.0        # N, the hardware's Coulomb friction at each cable: initial estimate, box centre
  viscous_nominal: 0.0        # N*s/m, the hardware's viscous friction at each cable
  inertia_nominal: 0.0        # kg, the hardware's reflected drive inertia J/r^2 at each cable
  static_nominal: 0.0         # N, the end effector's static friction per axis
  coulomb_box: 10.0           # N, box half-width about the nominal value (cut at 0 below)
  viscous_box: 20.0           # N*s/m, box half-width
  inertia_box: 5.0            # kg, box half-width
  static_box: 2.0             # N, box half-width
  gamma_coulomb: 10.0         # adaptation gain of the Coulomb estimates
  gamma_viscous: 100.0        # adaptation gain of the viscous estimates
  gamma_inertia: 5.0          # adaptation gain of the reflected inertias
  gamma_static: 50.0          # adaptation gain of the static-friction estimates
  gradient_filter_s: 0.1      # s, first-order low-pass of J^ s before the adaptation (averages the camera's noise); 0: off
  boost: 10.0                 # the gains x boost while the filtered J^ s is large (the learning transient); 1: off
  boost_level: 4.0e-3         # m/s, the filtered J^ s RMS at which the boost is half-way
  boost_time_s: 0.3           # s, averaging time of that RMS
  ls_rate: 0.05               # kappa of the per-cable 2x2 least-squares gain on the Coulomb and viscous estimates; 0: off (the gradient law)
  ls_initial: 4.0             # its Q at the start, x the base gains (shrinks along each cable's excited direction)
  ls_ceiling: 4.0             # Q's largest eigenvalue, x the base gains
  ls_floor: 0.2               # Q's smallest eigenvalue, x the base gains
