# Hard constraints (issue 23): two cars and a pedestrian at an intersection; car 1 shows car 2 its desired speed.
# Car 1 (player 1) wants θ* = 7 m/s; car 2 believes N(5, 1) and learns from car 1's actions. Every
# player keeps a 2 m distance from every other (shared constraints), its lane, speed and steering
# limits (its own); the game is solved by the augmented-Lagrangian iLQGames, player 1's
# demonstration by the augmented-Lagrangian iLQR, and every executed closed loop is checked
# against every constraint (docs/constraints.md).
scenario: intersection
parameters:
  theta: [7.0]
  prior_mean: [5.0]
rho1: 1.0
rho2: 1.0
models: [active, passive, complete]
solver:
  game:
    # half steps and μ₀ = 100: the settings of the constrained benchmark (intentdemo.benchmarks
    # --only constrained); the first inner solves contract slowly and are resumed
    initial_step: 0.5
    initial_penalty: 100.0
