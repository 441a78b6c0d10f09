# The Kamal-ol-molk as a lab has it: the default scenario (paradapt/scenarios/kamal.yaml) plus
# every plant effect of docs/simulation/plant-effects.md at a value representative of its
# hardware (24.4 kg*cm = 2.39 N*m motors on 3 cm drums, 1 mm cables, a 0.25 kg end effector).
# Each value's source is in that page. Run with `paradapt run --scenario paradapt/scenarios/kamal_lab.yaml`.
robot: kamal
controller: theorem1          # theorem1 | remark1 | nominal | pd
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
  camera_latency_s: 0.01      # s, a USB camera's exposure-to-host delay plus the marker detection
  camera_latency_jitter_s: 0.005  # s, uniform extra delay per frame (frames stay in order)
  camera_dropout: 0.0         # probability a frame is lost
  encoder_ppr: 30000          # pulses per revolution (x4 quadrature)
  drum_radius_m: 0.03
  velocity_noise: 0.0         # m/s, the velocity sensor Remark 1 assumes
  home_lengths: measured      # measured: true + N(0, home_error_m) per cable | nominal: from the nominal model | exact
  home_error_m: 1.0e-3        # m, standard deviation of each cable's measured home length (tape, 1 mm)
safety:
  max_error: 0.25             # m, tracking error that faults the run
  camera_stale_s: 0.05
  encoder_stale_cycles: 3
  hold: 2.0                   # N, holding pretension of the safe stop
  max_condition: 50.0         # largest cond(estimated J^T) before a safe stop ((40), box edges: 1.2-1.5)
  workspace_margin: 0.1       # m, workspace box = frame minus this margin
adaptation:                   # where the paper's Lyapunov argument does not hold (docs/paper/gains.md, "Gains")
  on_saturation: freeze       # freeze: hold the estimates in a cycle whose tensions were clipped or
                              # infeasible; integrate: adapt as printed (the paper)
  hold_after_clip_s: 1.0      # s, with freeze: keep holding this long after the last such cycle
  leakage_per_s: 0.0          # 1/s, sigma-modification toward the nominal values (0 = off)
startup:                      # docs/paper/gains.md, "Start-up"
  mode: smooth                # smooth: as below; paper: initial estimates, reference released at once
  identify_kinematics: true   # kinematic estimates from the camera and the measured lengths at home
  hold_s: 0.5                 # s, regulation at X_d(0) with adaptation running
  ramp_s: 1.0                 # s, the reference's speed ramps from 0 to the trajectory's (time warp)
plant:                        # effects real robots have (docs/simulation/plant-effects.md); all off in kamal.yaml
  cable_ea_n: 2.0e+4          # N, EA of a 1 mm braided UHMWPE cable (0.785 mm^2 x ~25 GPa)
  cable_damping_s: 2.0e-4     # s, Kelvin-Voigt: damping = this x EA/L (loss factor ~0.05 at 40 Hz)
  cable_extra_length_m: 0.3   # m, drum to the first pulley (added to each cable's free length)
  drum_inertia_kgm2: 1.0e-3   # kg*m^2 at the drum: rotor ~3 g*cm^2 x 50^2 gear + drum 1e-4 (1.1 kg at the cable)
  drive_coulomb: 2.0          # N at the cable: 0.06 N*m of gear and bearing friction on the 3 cm drum
  drive_viscous: 5.0          # N*s/m at the cable (0.0045 N*m*s/rad at the drum)
  torque_bandwidth_hz: 100.0  # Hz, the drive's current loop as a first-order lag (1.6 ms)
  torque_step: 0.08           # N, the torque command's resolution: 1 per mille of the 80 N rating
  static_friction: 0.1        # N per axis, the end effector brushing its backboard
  friction_velocity: 1.0e-3   # m/s, width of the friction's sign smoothing
  wrench:                     # external wrenches (N per axis), summed, from t_s on
    t_s: 2.0
    step: [0.0, 0.0]
    sinusoid: [0.05, 0.05]    # N, a cable's vibration / a fan's draft
    frequency_hz: 0.5
    noise: [0.05, 0.05]       # N standard deviation, band-limited
    bandwidth_hz: 5.0
  payload:                    # a payload change during the run
    t_s: 10.0
    mass_kg: 0.025            # kg, +10 % of the end effector (a marker or pen swapped in)
plant_substep_s: 5.0e-4       # plant integration step, s (velocity Verlet for this robot)

gain_presets:
  # Shipped defaults: tuned in simulation (docs/paper/gains.md, "Gains"); gamma_k is 10x below the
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
