# Tune Theorem 1's rho, gamma_k and Gamma on the Kamal-ol-molk for the 90th percentile of
# steady-state RMS error over perturbed scenarios: geometric error 5-15 % (c and d), camera
# latency 0 or 20 ms, camera noise 0.3 mm (3x the default); a faulted run counts 1 m,
# each run that saturated adds 1 mm. (The projection boxes are the default nominal +-15 %,
# so the scenario set's starts stay inside them.)
#   paradapt tune examples/kamal_robustness/tune.yaml --out tune/kamal
base:
  robot: kamal
  set:
    duration_s: 12.0               # steady state = the last 5 s
    initial_error: {m: 0.1}        # c and d take default_kin from the axis below
    sensors.camera_noise_m: 3.0e-4
controller: theorem1
start: default
search:
  rho: {range: [0.3, 5.0], log: true}
  gamma_k: {range: [0.03, 1.5], log: true}
  Gamma: {range: [0.1, 10.0], log: true}
scenarios:
  axes:
    initial_error.default_kin: [0.05, 0.1, 0.15]
    sensors.camera_latency_s: [0.0, 0.02]
  design: cartesian
objective:
  metric: steady_rms_error
  quantile: 0.9
  fault_value: 1.0
  saturation_penalty: 0.001
trials: 16
seed: 0
compare: [default, paper]
