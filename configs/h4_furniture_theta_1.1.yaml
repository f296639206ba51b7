# Paper H4, θ* = 1.1: furniture moving with ρ2 = 0 (task cost only). Player 1 (human) plans
# with iLQR over (x, μ, Σ, θ*); the robot's Gaussian belief starts at N(0.1, 0.4), ψ₀ = 0.6.
scenario: furniture
parameters:
  theta: [1.1]
rho1: 1.0
rho2: 0.0
models: [active, passive, complete]
