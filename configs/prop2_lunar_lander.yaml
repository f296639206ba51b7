# Proposition 2 (strategic intent demonstration), checked on the LQ lunar lander:
# ρ1 = 1, ρ2 = 0 and a correct initial estimate θ̂₀ = θ*: player 1's optimal active cost is at
# most its complete-information cost, strictly lower where the Jacobian condition holds.
scenario: lunar_lander
parameters: {theta: [25.0], theta_hat0: [25.0]}
rho1: 1.0
rho2: 0.0
models: [active, complete]
