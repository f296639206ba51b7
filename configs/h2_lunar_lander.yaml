# Paper H2: the pre-computed teaching law π̄¹ conveys an unforeseen change of intent.
# The human's landing target θ* is 25 m before step t = 20 and 50 m from step 20 on (t is a step
# index: time t·dt = 4 s); π̄¹ is computed once, assuming θ* = 25 throughout, and never
# recomputed (θ* enters π̄¹ as a state).
scenario: lunar_lander
rho1: 1.0
rho2: 4.0
models: [active, passive, complete]
theta_schedule:
  - {t: 0, theta: [25.0]}
  - {t: 20, theta: [50.0]}
metrics:
  convergence_fraction: 0.05
