# Intents of two dimensions under every belief model (issue 24, reproduce's check D2): the
# navigation game of d2_navigation.yaml (θ* = (4, 2), g_y switching to 0.5 at t = 12) with the
# Gaussian belief (full 2 × 2 covariance) and with the gradient-MLE point estimate, the learners'
# family expanded at θ* (truth: it leaks θ*), at the prior mean (prior) or on the grid (3 × 3
# equilibria over the range below, no leak). Run: intentdemo sweep d2_navigation_expansions
scenario: navigation
rho1: 1.0
rho2: 2.0
models: [active, passive, complete]
theta_schedule:
  - {t: 0, theta: [4.0, 2.0]}
  - {t: 12, theta: [4.0, 0.5]}
solver:
  game:
    theta_gain: implicit
    grid_nodes: 3
    grid_range: [[1.0, 5.0], [-0.5, 2.5]]
    grid_predictor: tangent
metrics:
  convergence_fraction: 0.1
plots: false
sweep:
  grid:
    solver.game.expansion: [truth, prior, grid]
    parameters.estimator: [gaussian, gradient_mle]
  path_states: [hx, hy]
