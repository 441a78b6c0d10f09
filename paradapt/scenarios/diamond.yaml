# Default scenario of the ARAS-Diamond spherical robot (paper section IV-B).
# Task coordinates X = [phi, gamma] in rad; efforts are joint torques in N*m.
robot: diamond
controller: theorem1          # theorem1 | remark1 | nominal | pd
gains: default
duration_s: 20.0
rate_hz: 1000.0
seed: 0
backend: sim
tracker: ideal
estimator: zoh                # X is measured at the loop rate here: nothing to propagate
trajectory:                   # (48): phi_d = pi/9 sin t + pi/2, gamma_d = pi/9 sin t + pi/3
  kind: sinusoids
  offset: [1.5707963267948966, 1.0471975511965976]
  amplitude: [0.3490658503988659, 0.3490658503988659]
  omega: [1.0, 1.0]
  phase: [0.0, 0.0]
initial_error:                # "about 10 % and 20 %" (the paper's): an extra offset of the initial
  default_kin: 0.10           # estimates from the NOMINAL values (Table II), on every kinematic /
  default_dyn: 0.20           # dynamic parameter
as_built:                     # the simulated robot's deviation from its description (docs/simulation/robot-as-built.md)
  mode: drawn                 # on top of the published parameter set (the plant's, against Table II's nominal)
  kinematic: 0.01             # cot(alpha) +/- 1 % (alpha +/- 0.3 deg: machining of the links' angles)
  dynamic: 0.05               # each of the 38 dynamic parameters +/- 5 % (CAD-derived masses and inertias)
  anchors_mm: 0.0             # described robots only
  attachments_mm: 0.0
  deviation: {}
projection:                   # projection boxes, centred on the robot's NOMINAL parameters
  kinematic: 0.2              # cot(alpha) in 1 * (1 -/+ 0.2): xi stays >= 0.5 of its true value
  dynamic: 0.9                # wide: 19 of the 38 are identifiable (docs: robots/paper-robots.md); a box that clips the others mid-run (0.5) drives cot(alpha) to its edge
  zero_halfwidth: 2.0e-4      # kg*m or kg*m^2: m_i rho_i,y and I_i,xy, I_i,yz (nominal 0); 0.002 costs 6-8x the steady error
effort:
  u_min: -2.0                 # unused for m = n (no null space)
  u_max: 2.0
  mu1: 0.5
  mu2: 0.5
  limit_lo: -2.0              # N*m, joint torque limit (control/robots/diamond.py)
  limit_hi: 2.0
sensors:
  camera_rate_hz: 1000.0      # the task-space angles, measured every cycle
  camera_noise_m: 1.0e-4      # rad here
  camera_latency_s: 0.0
  camera_latency_jitter_s: 0.0 # s, uniform extra delay per frame (frames stay in order)
  camera_dropout: 0.0
  encoder_ppr: 30000
  drum_radius_m: 0.03         # unused for revolute joints
  velocity_noise: 0.0
  home_lengths: measured      # the joints' home angles: true + N(0, home_error_m)
  home_error_m: 5.0e-4        # rad (0.03 deg: an index pulse on the motor side)
safety:
  max_error_m: 0.25           # m, tracking error on a position axis (none on this robot)
  max_error_rad: 0.5          # rad, tracking error on an orientation axis that faults the run
  start_tolerance_m: 0.01     # m, first camera frame against the homing pose
  start_tolerance_rad: 0.05   # rad, the same on an orientation axis
  saturated_cycles: 1000      # sustained clipping/infeasibility count before a safe stop (0: off)
  camera_stale_s: 0.05
  encoder_stale_cycles: 3
  hold: 0.0                   # N*m: the safe stop ramps the torques to zero
  max_condition: 50.0         # largest cond(estimated J^T) before a safe stop ((48), box edges: 1.0-2.5)
  workspace_margin: 0.05      # rad
adaptation:                   # where the paper's Lyapunov argument does not hold (docs: paper/gains.md)
  on_saturation: freeze       # freeze: hold the estimates in a cycle whose tensions were clipped or
                              # infeasible; integrate: adapt as printed (the paper)
  hold_after_clip_s: 1.0      # s, with freeze: keep holding this long after the last such cycle
  leakage_per_s: 0.0          # 1/s, sigma-modification toward the nominal values (0 = off)
startup:                      # docs: paper/gains.md, "Start-up"
  mode: smooth                # smooth: as below; paper: initial estimates, reference released at once
  identify_kinematics: false  # none for this robot: cot(alpha) is not identifiable at the home pose (control/startup.py)
  hold_s: 0.5                 # s, regulation at X_d(0) with adaptation running
  ramp_s: 1.0                 # s, the reference's speed ramps from 0 to the trajectory's (time warp)
plant:                        # effects real robots have, all OFF here (docs/simulation/plant-effects.md); at the joints:
  drive_coulomb: 0.0          # N*m, Coulomb friction of each joint's drive train
  drive_viscous: 0.0          # N*m*s/rad, viscous friction of each joint's drive train (beyond the model's F_v)
  torque_bandwidth_hz: 0.0    # Hz, the motor's torque loop as a first-order lag; 0: none
  torque_step: 0.0            # N*m, torque command quantum; 0: none
  static_friction: 0.0        # N*m per task axis (phi, gamma)
  friction_velocity: 1.0e-3   # rad/s, width of the friction's sign smoothing
  wrench: {t_s: 0.0, step: [], sinusoid: [], frequency_hz: 1.0, noise: [], bandwidth_hz: 5.0}  # N*m per task axis
plant_substep_s: 2.5e-4

gain_presets:
  default:
    theorem1: {K1: [4.0, 4.0], K2: [16.0, 16.0], delta: 100.0, rho: 1.0, Gamma: [1.0], gamma_k: [3.0]}
    nominal:  {K1: [4.0, 4.0], K2: [16.0, 16.0], delta: 100.0, rho: 1.0, Gamma: [0.0], gamma_k: [0.0]}
    remark1:  {K1: [4.0, 4.0], K2: [8.0, 8.0], delta: 100.0, rho: 0.0, Gamma: [1.0], gamma_k: [3.0]}
    pd:       {K1: [4.0, 4.0], K2: [16.0, 16.0], delta: 100.0, rho: 0.0, Gamma: [0.0], gamma_k: [0.0]}
  # The paper's (49) for Remark 1: K = 4 I, Pi = 8 I, Gamma = I, gamma_1 = 3.
  paper:
    theorem1: {K1: [4.0, 4.0], K2: [8.0, 8.0], delta: 100.0, rho: 1.0, Gamma: [1.0], gamma_k: [3.0]}
    nominal:  {K1: [4.0, 4.0], K2: [8.0, 8.0], delta: 100.0, rho: 1.0, Gamma: [0.0], gamma_k: [0.0]}
    remark1:  {K1: [4.0, 4.0], K2: [8.0, 8.0], delta: 100.0, rho: 0.0, Gamma: [1.0], gamma_k: [3.0]}
    pd:       {K1: [4.0, 4.0], K2: [8.0, 8.0], delta: 100.0, rho: 0.0, Gamma: [0.0], gamma_k: [0.0]}
friction:                     # the terms of the *_friction laws (docs/paper/friction.md), at the joints
  gamma_coulomb: 10.0         # adaptation gain of each joint's Coulomb estimate (N*m)
  gamma_viscous: 0.0          # the joints' viscous friction is in the model's own F_v (fv_phi, fv_gamma)
