# Learner inference, validation on the lunar lander: the simulated autopilot learns with
# α = 0.45 from θ̂₀ = 3 m (the demonstrator's model says α = 0.3, θ̂₀ = 0); the passive and active
# runs are fitted (α and θ̂₀ free, σ estimated) and compared with that truth. The autopilot's
# action noise σ is swept (the human's is 0.05 m/s² throughout), 50 seeds each: the summary gives
# the mean ± std of each parameter's error and the coverage of the ±2σ (Laplace) intervals.
# Run: intentdemo sweep inference_validation_lander --workers 2   (docs/inference.md)
scenario: lunar_lander
rho1: 1.0
rho2: 4.0
models: [active, passive]
learners:
  autopilot: {step: 0.45, initial: [3.0]}
fit:
  models: [passive, active]
noise:
  sigma: {human: 0.05}
plots: false
sweep:
  grid:
    noise.sigma.autopilot: [0.01, 0.03, 0.1, 0.3]
    noise.seed: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39, 40, 41, 42, 43, 44, 45, 46, 47, 48, 49]
  path_states: [px, py]
