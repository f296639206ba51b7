# H3 under every belief model: the regret sweep of h3_platooning_regret for each θ-gain × policy
# family (docs/belief_models.md; reproduce's "BM" check). That sweep is θ* over linspace(0.1, 0.9,
# 10) × 10 randomised starts, ρ1 = 1, ρ2 = 0; here for each θ-gain {lq, implicit} × expansion of
# the AVs' policy family {truth, prior, grid}.
# The grid spans each AV's prior μ₀ ± 2σ₀ (σ₀ = 1), not the default ±3σ₀: at lanes 3σ₀ away
# (θ ≈ −2 or 4) iLQGames fails to converge from some starts (the cars' game cycles; e.g. the node
# θ = 3.96 of start_seed 3), and a grid whose node does not converge cannot be built.
# Run: intentdemo sweep belief_models_h3_platooning   (600 points)
scenario: platooning
rho1: 1.0
rho2: 0.0
models: [active, passive, complete]
solver:
  game:                       # as h3_platooning_regret.yaml: half iLQGames steps
    initial_step: 0.5
    max_iterations: 1000
    grid_nodes: 9
    grid_sigmas: 2.0
sweep:
  grid:
    solver.game.expansion: [truth, prior, grid]
    solver.game.theta_gain: [lq, implicit]
    parameters.theta: [0.1, 0.18888888888888888, 0.2777777777777778, 0.3666666666666667,
                       0.4555555555555556, 0.5444444444444445, 0.6333333333333333,
                       0.7222222222222222, 0.8111111111111111, 0.9]
    parameters.start_seed: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
  path_states: [px1, py1]     # the human lead car
