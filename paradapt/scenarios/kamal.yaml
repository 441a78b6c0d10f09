# Default scenario of the Kamal-ol-molk cable robot (paper section IV-A).
# Units are SI. Every key is documented in paradapt/scenario.py; override any
# of them with `paradapt run --set KEY=VALUE` (dotted keys for sections).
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
initial_error:                # initial estimate = true value * (1 + error)
  c: 0.10
  d: -0.10
  m: 0.10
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
  camera_dropout: 0.0         # probability a frame is lost
  encoder_ppr: 30000          # pulses per revolution (x4 quadrature)
  drum_radius_m: 0.03
  velocity_noise: 0.0         # m/s, the velocity sensor Remark 1 assumes
safety:
  max_error: 0.25             # m, tracking error that faults the run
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
plant_substep_s: 5.0e-4       # plant integration step, s (velocity Verlet for this robot)

gain_presets:
  # Shipped defaults: tuned in simulation (docs: paper/gains.md); gamma_k is 10x below the
  # paper's and rho 10x above it.
  default:
    theorem1: {K1: [10.0, 10.0], K2: [50.0, 50.0], delta: 100.0, rho: 1.0, Gamma: [1.0], gamma_k: [0.2, 0.2]}
    nominal:  {K1: [10.0, 10.0], K2: [50.0, 50.0], delta: 100.0, rho: 1.0, Gamma: [0.0], gamma_k: [0.0, 0.0]}
    remark1:  {K1: [10.0, 10.0], K2: [5.0, 5.0], delta: 100.0, rho: 0.0, Gamma: [5.0], gamma_k: [0.05, 0.05]}
    pd:       {K1: [10.0, 10.0], K2: [50.0, 50.0], delta: 100.0, rho: 0.0, Gamma: [0.0], gamma_k: [0.0, 0.0]}
  # The paper's (41): K1 = 10 I, K2 = 50 I, Gamma = 5, gamma_1 = gamma_2 = 2, rho = 0.1, epsilon = 0.01.
  paper:
    theorem1: {K1: [10.0, 10.0], K2: [50.0, 50.0], delta: 100.0, rho: 0.1, Gamma: [5.0], gamma_k: [2.0, 2.0]}
    nominal:  {K1: [10.0, 10.0], K2: [50.0, 50.0], delta: 100.0, rho: 0.1, Gamma: [0.0], gamma_k: [0.0, 0.0]}
    remark1:  {K1: [10.0, 10.0], K2: [5.0, 5.0], delta: 100.0, rho: 0.0, Gamma: [5.0], gamma_k: [2.0, 2.0]}
    pd:       {K1: [10.0, 10.0], K2: [50.0, 50.0], delta: 100.0, rho: 0.0, Gamma: [0.0], gamma_k: [0.0, 0.0]}
