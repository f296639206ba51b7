# Proposition 1 (effective intent demonstration), checked on the LQ lunar lander:
# ρ1 = 0, ρ2 > 0. The proof's teaching policy u¹ = π¹(x; θ*) is the passive model; the optimal
# teaching law (active) must have no larger cumulative estimate error Σ_t ‖θ̂_t − θ*‖².
scenario: lunar_lander
rho1: 0.0
rho2: 1.0
models: [active, passive]
