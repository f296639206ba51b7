# Learner inference, validation on furniture moving (H4, θ* = 1.1): the simulated robot's
# Gaussian belief starts at N(0.5, 0.8) (the demonstrator's model: N(0.1, 0.4)); its active
# (ρ2 = 0) and passive runs are fitted (prior mean and variance free, likelihood covariance fixed
# at I, σ estimated) and compared with that truth. The robot's action noise σ is swept (the human's is 0.01), 50 seeds.
# Run: intentdemo sweep inference_validation_furniture --workers 2   (docs/inference.md)
scenario: furniture
rho1: 1.0
rho2: 0.0
models: [active, passive]
learners:
  robot: {prior_mean: [0.5], prior_cov: 0.8}
fit:
  models: [active, passive]
noise:
  sigma: {human: 0.01}
plots: false
sweep:
  grid:
    noise.sigma.robot: [0.003, 0.01, 0.03, 0.1]
    noise.seed: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39, 40, 41, 42, 43, 44, 45, 46, 47, 48, 49]
  path_states: [pR_x, pR_y]
