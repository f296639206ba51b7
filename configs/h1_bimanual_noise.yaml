# Paper H1 under actuation noise (the hardware validation): every ratio ρ2/ρ1 of the H1 sweep
# with 20 noise seeds. Both arms' executed velocities get Gaussian noise of σ = 0.02 m/s per
# component and step (designed: 2 cm/s, about 5 % of the arms' typical speed here); active,
# passive and complete share a seed's noise sequence. The summary and plots give mean ± std
# over the seeds for each ratio.
# Run: intentdemo sweep h1_bimanual_noise --workers 2
scenario: bimanual
rho1: 1.0
models: [active, passive, complete]
metrics:
  convergence_fraction: 0.1
noise:
  sigma: {left: 0.02, right: 0.02}
sweep:
  grid:
    ratio: [0.25, 0.5, 1, 2, 4, 8]
    noise.seed: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]
  path_states: [p1x, p1y]
