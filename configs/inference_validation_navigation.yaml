# Learner inference in two dimensions, validation on the navigation game (θ = the person's goal
# (g_x, g_y)): the simulated robot's Gaussian belief starts at N((3.5, 1.6), [[0.8, 0.2], [0.2, 0.6]])
# (the demonstrator's model: N((3, 1), [[1, 0.3], [0.3, 0.5]])); its active and passive runs are
# fitted (the 2-D prior mean and the 2 × 2 prior covariance free, likelihood covariance fixed at
# I, σ estimated) and compared with that truth, per component. The robot's action noise σ is
# swept (the person's is 0.01), 50 seeds.
# Run: intentdemo sweep inference_validation_navigation --workers 2   (docs/inference.md)
scenario: navigation
rho1: 1.0
rho2: 2.0
models: [active, passive]
learners:
  robot: {prior_mean: [3.5, 1.6], prior_cov: [[0.8, 0.2], [0.2, 0.6]]}
fit:
  models: [active, passive]
noise:
  sigma: {person: 0.01}
plots: false
sweep:
  grid:
    noise.sigma.robot: [0.003, 0.01, 0.03]
    noise.seed: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39, 40, 41, 42, 43, 44, 45, 46, 47, 48, 49]
  path_states: [hx, hy]
