# paradapt gains file: paradapt run --gains best_gains.yaml
robot: kamal
controller: theorem1
gains:
  K1: [10.0, 10.0]
  K2: [50.0, 50.0]
  delta: 100.0
  rho: 2.6142531840857197
  Gamma: [3.2615964379583087]
  gamma_k: [0.14978766203420604]
objective: 0.0002508727680210755
note: 'paradapt tune: best of 16 trials, objective 0.9-quantile of steady_rms_error'
