# Paper H3, the regret sweep: θ* over linspace(0.1, 0.9, 10) with 10 randomised starts each
# (platooning's start_seed: x₀ = nominal + U(−0.4, 0) on all 12 components, μ₀ ~ U(0.9, 1.0) per
# AV, Σ₀ = 1, as the authors' sweep). ρ1 = 1, ρ2 = 0. Every point runs active, passive and
# complete; sweep_metrics.png shows each player's regret against the complete-information run,
# mean ± std over the 10 starts, against θ*.
# Run: intentdemo sweep h3_platooning_regret   (100 points, ~0.6 s each)
scenario: platooning
rho1: 1.0
rho2: 0.0
models: [active, passive, complete]
solver:
  game:                       # as configs/h3_platooning.yaml: full iLQGames steps cycle from some
    initial_step: 0.5         # randomised starts (the collision penalty is not convex); half
    max_iterations: 1000      # steps converge on all 100 starts of this sweep
sweep:
  grid:
    parameters.theta: [0.1, 0.18888888888888888, 0.2777777777777778, 0.3666666666666667,
                       0.4555555555555556, 0.5444444444444445, 0.6333333333333333,
                       0.7222222222222222, 0.8111111111111111, 0.9]
    parameters.start_seed: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
  path_states: [px1, py1]     # the human lead car
