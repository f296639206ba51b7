# Paper H3 with a hard minimum gap (issue 23): the human's car and each AV keep ≥ 0.7 m apart.
# As configs/h3_platooning.yaml (θ* = 0.3, ρ1 = 1, ρ2 = 0, both AVs' beliefs N(1, 1)), plus the
# shared constraint ‖p¹ − pʲ‖ ≥ min_gap at every step (platooning's min_gap; without it the human
# and AV2 close to 0.63 m). The game is the augmented-Lagrangian equilibrium, the human's
# demonstration keeps the gaps, and every closed loop is checked against them.
scenario: platooning
parameters:
  theta: [0.3]
  start_seed: -1
  min_gap: 0.7
rho1: 1.0
rho2: 0.0
models: [active, passive, complete]
solver:
  game:
    initial_step: 0.5         # as configs/h3_platooning.yaml
    max_iterations: 1000
