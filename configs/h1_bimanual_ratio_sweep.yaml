# Paper H1 (bi-manual pot lifting): the weight ratio ρ2/ρ1 of the left arm's demonstration.
# ρ1 = 1; every ratio ρ2/ρ1 of the grid is one point, each with the active, passive and
# complete-information models. Claims: the right arm's estimate error reaches 10 % of its
# initial value in fewer steps under active than passive, no more steps as the ratio grows,
# and the left arm's path deviates more from passive as the ratio grows ("exaggeration").
# Run: intentdemo sweep h1_bimanual_ratio_sweep
scenario: bimanual
rho1: 1.0
models: [active, passive, complete]
metrics:
  convergence_fraction: 0.1
sweep:
  grid:
    ratio: [0.25, 0.5, 1, 2, 4, 8]
  path_states: [p1x, p1y]     # the certain (left) arm's end-effector
