# Theorem 1 against the non-adaptive law (7) on the Kamal-ol-molk: initial geometric error
# 0-20 % (both c and d start that fraction too large; m starts 10 % off as in the default
# scenario), camera noise 0-0.5 mm, 20 seeds each: 2 x 5 x 3 x 20 = 600 runs of 20 s.
#   paradapt sweep examples/kamal_robustness/sweep.yaml --out sweeps/kamal_robustness
base:
  robot: kamal
  set:
    initial_error: {m: 0.1}        # c and d take default_kin from the axis below
    projection.kinematic: 0.25     # c, d boxes nominal +-25 %, so that every start (up to 20 %) lies inside
axes:
  controller: [theorem1, nominal]
  initial_error.default_kin: {range: [0.0, 0.2], num: 5}
  sensors.camera_noise_m: [0.0, 2.5e-4, 5.0e-4]
  seed: {range: [0, 19], step: 1}
metrics: [steady_rms_error, steady_max_error, rms_error, max_error, saturations, tension_max_n, estimates]
options:
  group_by: controller
