# A variant of kamal.yaml (docs/figures/margins.md): Theorem 1 with twice the velocity-loop
# gain (K2 = 100 I instead of 50 I), on the effects whose margin the shipped gains leave below
# 3x the lab value and that a stiffer loop could help (static friction, wrenches), on the drive
# friction, and on two effects a stiffer loop could hurt (torque lag, payload).
base:
  robot: kamal
  set:
    duration_s: 10.0
    gain_presets.default.theorem1.K2: [100.0, 100.0]
lab: ../scenarios/kamal_lab.yaml
laws: [theorem1]
seeds: 10
multiples: [0.01, 0.03, 0.1, 0.3, 1, 3, 10, 30, 100]
search: bisect
steady_rms_limit: 1.0e-3        # m, per task axis
effects:
  drive_coulomb:
    label: drive-train Coulomb friction
    scale: [plant.drive_coulomb]
  torque_lag:
    label: torque-loop lag (1/bandwidth)
    inverse: [plant.torque_bandwidth_hz]   # x k: bandwidth / k (a k times longer lag)
  static_friction:
    label: end-effector static friction
    scale: [plant.static_friction]
  wrenches:
    label: external wrenches (sinusoid + noise)
    scale: [plant.wrench.sinusoid, plant.wrench.noise]
    with: [plant.wrench.t_s, plant.wrench.frequency_hz, plant.wrench.bandwidth_hz]
  payload:
    label: payload change
    scale: [plant.payload.mass_kg]
    set: {plant.payload.t_s: 5.0}     # at the start of the steady window (the lab's 10 s is the run's end)
