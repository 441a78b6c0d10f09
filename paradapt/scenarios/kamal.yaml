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
estimator: encoders           # X between camera frames: zoh (hold) | encoders (propagate)
trajectory:
  kind: figure_eight          # figure_eight (40) | circle | min_jerk | sinusoids
initial_error:                # initial estimate = true value * (1 + error)
  c: 0.10
  d: -0.10
  m: 0.10
projection: 0.15              # box of every estimate: initial * (1 -/+ projection)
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
  workspace_margin: 0.1       # m, workspace box = frame minus this margin
plant_substep_s: 5.0e-4       # plant integration step, s (velocity Verlet for this robot)

gain_presets:
  # Shipped defaults: tuned in simulation (README "Gains"); gamma_k is 10x below the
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
