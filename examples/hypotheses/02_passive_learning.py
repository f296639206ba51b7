"""
2. What an uncertain agent's estimate does when nobody teaches
==============================================================

In the *passive* model the human plays its complete-information policy π¹(x; θ*) and the
autopilot updates its point estimate with the gradient-MLE rule (paper eq. (4)):

.. code-block:: text

    θ̂⁺ = θ̂ − α ∇_θ̂ ‖u¹ − π¹(x; θ̂)‖² = θ̂ + 2α K_θᵀ K_θ (θ* − θ̂).

The error contracts by exactly σ(I − 2αK_θᵀK_θ) per step, whatever the state: the proof of
Proposition 1. The step size α decides how fast the autopilot learns.
"""

# %%
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from intentdemo.experiment.config import ExperimentConfig
from intentdemo.experiment.pipeline import run_experiment

fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.2))
for alpha in (0.05, 0.15, 0.3, 0.6):
    cfg = ExperimentConfig(scenario="lunar_lander", parameters={"mle_step": alpha},
                           models=["passive"])
    res = run_experiment(cfg)
    run = res.runs["passive"]
    err = np.abs(run.means[:, 0, 0] - run.theta_true[:, 0])
    K = res.game.theta_gain(res.scenario, 0)[:, 0, 0]
    line, = ax1.plot(run.t, run.means[:, 0, 0], label=f"α = {alpha}")
    resolved = err[:-1] > 1e-9 * err[0]            # ratios of round-off-sized errors mean nothing
    ax2.semilogy(run.t[1:][resolved], err[1:][resolved] / err[:-1][resolved], color=line.get_color())
    ax2.semilogy(run.t[1:], np.abs(1 - 2 * alpha * K ** 2), ":", color=line.get_color())
    print(f"α = {alpha}: steps to 5 % of the initial error: "
          f"{res.metrics['passive']['estimates']['autopilot']['steps_to_reach'][0]}")
ax1.axhline(25.0, ls="--", color="k", label="θ*")
ax1.set(xlabel="time [s]", ylabel="autopilot's estimate θ̂", title="passive learning")
ax1.legend()
ax2.set(xlabel="time [s]", title="error ratio per step (solid) = |1 − 2αK_θ²| (dotted)")
fig.tight_layout()
fig.savefig("02_passive_learning.png", dpi=100)
