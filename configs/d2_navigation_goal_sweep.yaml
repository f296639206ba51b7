# A sweep over one component of θ* (issue 24): the person's goal g_y from −0.25 to 2.25 at g_x = 4
# (constant θ*), the robot's Gaussian belief N((3, 1), [[1, 0.3], [0.3, 0.5]]), the grid family of
# d2_navigation.yaml; active against passive per component of the goal.
# Run: intentdemo sweep d2_navigation_goal_sweep
scenario: navigation
parameters:
  theta: [4.0, 2.0]
rho1: 1.0
rho2: 2.0
models: [active, passive]
solver:
  game:
    theta_gain: implicit
    expansion: grid
    grid_nodes: 3
    grid_sigmas: 2.0
    grid_predictor: tangent
metrics:
  convergence_fraction: 0.1
plots: false
sweep:
  grid:
    parameters.theta[1]: [-0.25, 0.375, 1.0, 1.625, 2.25]
  path_states: [hx, hy]
