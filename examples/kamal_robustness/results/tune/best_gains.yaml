# paradapt gains file: paradapt run --gains best_gains.yaml
robot: kamal
controller: theorem1
gains:
  K1: [10.0, 10.0]
  K2: [50.0, 50.0]
  delta: 100.0
  rho: 0.5988689530231324
  Gamma: [1.4951002466239764]
  gamma_k: [0.040059198482828455]
objective: 0.00021290144173883414
note: 'paradapt tune: best of 16 trials, objective 0.9-quantile of steady_rms_error'
