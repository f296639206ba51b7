# What a wrong learner model costs on H1 (bi-manual pot lifting, ρ2/ρ1 = 1), and what inferring
# it recovers. The demonstrator's model is the scenario's (α = 0.015, θ̂₀ = 0); the simulated
# right arm's true α is 0.25×…4× that, or its true θ̂₀ is off by ±1σ, ±2σ with σ := 0.03 m
# (designed: a fifth of the handle offset). Models: active, active_oracle (knows the truth),
# active_inferred (fits α, θ̂₀ to the first 8 steps, re-plans), passive. Both arms' velocities
# carry σ = 0.02 m/s noise (the H1 noise config's level); 10 seeds per mismatch.
# Not a shipped config: α = 4×0.015 breaks Proposition 1's condition on purpose.
# Run: intentdemo sweep docs/inference/h1_learner_mismatch.yaml --workers 2
scenario: bimanual
rho1: 1.0
rho2: 1.0
models: [active, active_oracle, active_inferred, passive]
fit:
  replan_at: 8
noise:
  sigma: {left: 0.02, right: 0.02}
metrics:
  convergence_fraction: 0.1
plots: false
sweep:
  grid:
    learners.right: [{step: 0.00375}, {step: 0.0075}, {step: 0.015}, {step: 0.03}, {step: 0.06},
                     {initial: [-0.06]}, {initial: [-0.03]}, {initial: [0.03]}, {initial: [0.06]}]
    noise.seed: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
  path_states: [p1x, p1y]
