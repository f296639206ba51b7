# What a wrong learner model costs on H2 (lunar lander, θ* 25 → 50 at t = 20), and what inferring
# it recovers. The demonstrator's model is the scenario's (α = 0.3, θ̂₀ = 0); the simulated
# autopilot's true α is 0.25×…4× that, or its true θ̂₀ is off by ±1σ, ±2σ with σ := 5 m (designed:
# a fifth of the first target). Models: active (plans and tracks with the wrong model),
# active_oracle (knows the truth), active_inferred (fits α, θ̂₀ to the first 10 steps, re-plans),
# passive. Both players' controls carry σ = 0.05 m/s² noise; 10 seeds per mismatch.
# Not a shipped config: α = 4×0.3 breaks Proposition 1's condition on purpose (the verifier
# warns estimator_unstable there).
# Run: intentdemo sweep docs/inference/h2_learner_mismatch.yaml --workers 2
scenario: lunar_lander
rho1: 1.0
rho2: 4.0
models: [active, active_oracle, active_inferred, passive]
theta_schedule:
  - {t: 0, theta: [25.0]}
  - {t: 20, theta: [50.0]}
fit:
  replan_at: 10
noise:
  sigma: {human: 0.05, autopilot: 0.05}
metrics:
  convergence_fraction: 0.05
plots: false
sweep:
  grid:
    learners.autopilot: [{step: 0.075}, {step: 0.15}, {step: 0.3}, {step: 0.6}, {step: 1.2},
                         {initial: [-10.0]}, {initial: [-5.0]}, {initial: [5.0]}, {initial: [10.0]}]
    noise.seed: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
