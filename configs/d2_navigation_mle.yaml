# The same as d2_navigation.yaml with the gradient-MLE point estimate (θ̂₀ = (3, 1), step α = 0.15)
# instead of the Gaussian belief: θ* switches in g_y only (2 → 0.5 at t = 12). A point estimate
# has no prior σ₀, so the grid's range is given per component.
scenario: navigation
parameters:
  estimator: gradient_mle
rho1: 1.0
rho2: 2.0
models: [active, passive, complete]
theta_schedule:
  - {t: 0, theta: [4.0, 2.0]}
  - {t: 12, theta: [4.0, 0.5]}
solver:
  game:
    theta_gain: implicit
    expansion: grid
    grid_nodes: 3
    grid_range: [[1.0, 5.0], [-0.5, 2.5]]
    grid_predictor: tangent
metrics:
  convergence_fraction: 0.1
