# Learner inference, validation on the bi-manual arms (H1): the simulated right arm learns with
# α = 0.02 from θ̂₀ = 0.03 m (the demonstrator's model: α = 0.015, θ̂₀ = 0); its passive and
# active runs are fitted (α and θ̂₀ free, σ estimated) and compared with that truth. The right
# arm's velocity noise σ is swept (the left arm's is 0.01 m/s throughout), 50 seeds each.
# Run: intentdemo sweep inference_validation_bimanual --workers 2   (docs/inference.md)
scenario: bimanual
rho1: 1.0
rho2: 1.0
models: [active, passive]
learners:
  right: {step: 0.02, initial: [0.03]}
fit:
  models: [passive, active]
noise:
  sigma: {left: 0.01}
metrics:
  convergence_fraction: 0.1
plots: false
sweep:
  grid:
    noise.sigma.right: [0.002, 0.005, 0.01, 0.02]
    noise.seed: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39, 40, 41, 42, 43, 44, 45, 46, 47, 48, 49]
