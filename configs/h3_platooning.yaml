# Paper H3: three-vehicle platooning, ρ1 = 1, ρ2 = 0. The human lead car (player 1) plans with
# iLQR over (x, μ², Σ², μ³, Σ³, θ*); each AV keeps its own Gaussian belief N(1, 1) over the
# target lane θ*. Regret of every player is against the complete-information run.
# Randomised starts of the paper's sweep: parameters.start_seed ≥ 0 (x₀ + U(−0.4, 0),
# μ₀ ~ U(0.9, 1.0)); sweep parameters.theta over linspace(0.1, 0.9, 10) × start_seed 0..9.
scenario: platooning
parameters:
  theta: [0.3]
  start_seed: -1
rho1: 1.0
rho2: 0.0
models: [active, passive, complete]
solver:
  game:
    # Full iLQGames steps cycle from some randomised starts (the collision penalty is not
    # convex); half steps converged on 99 of the sweep's 100 starts within 300 iterations.
    initial_step: 0.5
    max_iterations: 1000
