# Intents of two dimensions (issue 24): the person's goal θ* = (g_x, g_y) is uncertain to the
# robot, whose Gaussian belief N(μ, Σ) has a full 2 × 2 covariance (prior μ₀ = (3, 1),
# Σ₀ = [[1, 0.3], [0.3, 0.5]]). θ* switches in one component only: g_y 2 → 0.5 at t = 12
# (2.4 s), g_x stays 4; the teaching law π̄¹ is computed once, for θ* = (4, 2), and never
# recomputed (θ* enters it as a state: H2's question in 2-D — can the person convey a change of
# one component without disturbing the belief in the other?). The learners' policy family is the
# grid (no θ* leak): 3 × 3 equilibria over μ₀ ± 2σ₀ per component, exact slopes, solved by
# continuation (docs/belief_models.md).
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
    expansion: grid
    grid_nodes: 3
    grid_sigmas: 2.0
    grid_predictor: tangent
metrics:
  convergence_fraction: 0.1
