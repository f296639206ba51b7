# Paper H4, θ* = 0.3: furniture moving with ρ2 = 0 (task cost only). Player 1 (human) plans
# with iLQR over (x, μ, Σ, θ*); the robot's Gaussian belief starts at N(0.1, 0.4), ψ₀ = 0.6.
# The authors' geometry: their angle rate is this rigid rod with ψ measured clockwise (the mirror
# image y → −y), so their robot start p^R₀ = (2, −2) is (2, +2) here (tests/test_furniture.py
# checks that both runs agree to 1e-12; docs/differences.md).
scenario: furniture
parameters:
  theta: [0.3]
  x0: [2.0, 2.0, 0.6]       # p^R_x, p^R_y, ψ₀
rho1: 1.0
rho2: 0.0
models: [active, passive, complete]
