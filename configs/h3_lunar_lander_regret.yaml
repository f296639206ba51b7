# Paper H3 in its second environment, the lunar lander: the paper's regret figure covers "both
# environments" (the authors' plotting script reads lunar_lander_no_teaching.mat, i.e. ρ2 = 0).
# ρ1 = 1, ρ2 = 0; player 1's (and the autopilot's) regret against the complete-information run
# over the human's landing target θ* ∈ {5, 10, …, 50} m (designed here: the authors' θ grid was
# not published). The game is LQ and noise-free, so each θ* is one deterministic run.
# Run: intentdemo sweep h3_lunar_lander_regret
scenario: lunar_lander
rho1: 1.0
rho2: 0.0
models: [active, passive, complete]
sweep:
  grid:
    parameters.theta: [5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0, 45.0, 50.0]
  path_states: [px, py]       # the lander
