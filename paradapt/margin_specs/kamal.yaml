# Robustness margins of the Kamal-ol-molk (`paradapt margins`, docs/guides/margins.md): for each
# plant effect of docs/simulation/plant-effects.md and for the robot-as-built deviation, the
# largest multiple of its lab value (paradapt/scenarios/kamal_lab.yaml) at which each law keeps
# the steady RMS <= 1 mm per axis with no fault on seeds 0-9. One effect at a time on the
# default scenario (the robot as built, every other effect off), 10 s runs (steady window:
# the last 5 s).
base:
  robot: kamal
  set: {duration_s: 10.0}
lab: ../scenarios/kamal_lab.yaml
laws:
  paradapt: [theorem1, nominal, pd]
  mujoco: [theorem1]            # MuJoCo models the rigid robot: the effects it refuses are "not modelled"
seeds: 10
multiples: [0.01, 0.03, 0.1, 0.3, 1, 3, 10, 30, 100]
search: bisect
steady_rms_limit: 1.0e-3        # m, per task axis
effects:
  deviation:
    label: robot as built (c, d, m, home lengths)
    scale: [as_built.kinematic, as_built.dynamic, sensors.home_error_m]
    multiples: [0.3, 1, 2, 3, 5]      # as_built.dynamic is allowed up to 0.5 (x5)
  cable_elasticity:
    label: cable compliance (1/EA)
    inverse: [plant.cable_ea_n]       # x k: EA / k (the cable k times softer)
    with: [plant.cable_damping_s, plant.cable_extra_length_m]
    multiples: [1, 3, 10, 30, 100]    # stiffer than the lab cable costs substeps, not error
  drum_inertia:
    label: drum inertia (with the lab cables)
    scale: [plant.drum_inertia_kgm2]
    with: [plant.cable_ea_n, plant.cable_damping_s, plant.cable_extra_length_m]
  drive_coulomb:
    label: drive-train Coulomb friction
    scale: [plant.drive_coulomb]
  drive_viscous:
    label: drive-train viscous friction
    scale: [plant.drive_viscous]
  torque_lag:
    label: torque-loop lag (1/bandwidth)
    inverse: [plant.torque_bandwidth_hz]   # x k: bandwidth / k (a k times longer lag)
  torque_quantisation:
    label: torque quantisation
    scale: [plant.torque_step]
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
  camera_jitter:
    label: camera latency jitter (with 10 ms latency)
    scale: [sensors.camera_latency_jitter_s]
    with: [sensors.camera_latency_s]
    multiples: [0.1, 0.3, 1, 2, 4, 8]   # the jitter is allowed up to 0.04 s (x8)
