# H4 under every belief model: furniture moving at θ* = 0.3 and 1.1 for each θ-gain × policy
# family (docs/belief_models.md; reproduce's "BM" check). ρ1 = 1, ρ2 = 0, θ* ∈ {0.3, 1.1}, the
# robot's Gaussian belief N(0.1, 0.4), for each θ-gain
# {lq, implicit} × expansion of the robot's policy family {truth, prior, grid (K = 9 nodes over
# μ₀ ± 3σ₀ = [−1.80, 2.00])}.
# The start is the H4 configs' (the authors' geometry, p^R₀ = (2, +2) here; h4_furniture_theta_0.3.yaml).
# Run: intentdemo sweep belief_models_h4_furniture   (12 points)
scenario: furniture
parameters:
  x0: [2.0, 2.0, 0.6]         # p^R_x, p^R_y, ψ₀
rho1: 1.0
rho2: 0.0
models: [active, passive, complete]
solver:
  game:
    grid_nodes: 9
sweep:
  grid:
    solver.game.expansion: [truth, prior, grid]
    solver.game.theta_gain: [lq, implicit]
    parameters.theta: [0.3, 1.1]
  path_states: [pR_x, pR_y]   # the robot's handle
