"""
7. Infer the learner, then demonstrate
======================================

The paper assumes the demonstrator knows how the uncertain player learns: its MLE step α and its
initial estimate θ̂₀. Here the lunar lander's autopilot learns *faster* than the human's model
of it says (α = 0.75 instead of 0.3) and starts from θ̂₀ = 4 m instead of 0. Three human
demonstrators teach it the landing target θ* = 25 → 50 m:

* **active** plans with the wrong model (and tracks the autopilot's belief with it);
* **active_inferred** watches the first 10 steps, fits α and θ̂₀ by maximum likelihood of the
  autopilot's observed controls (``intentdemo.fit``), re-plans with the fitted model and goes on;
* **active_oracle** knows the true model from the start.
"""

# %%
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import intentdemo

truth = {"autopilot": {"step": 0.75, "initial": [4.0]}}
res = intentdemo.run("h2_lunar_lander", learners=truth, plots=False,
                     models=["passive", "active", "active_inferred", "active_oracle"],
                     **{"fit.replan_at": 10, "noise.sigma": {"human": 0.05, "autopilot": 0.05}})

# %%
# The fit the re-planning demonstrator made at t = 10 (value ± Laplace std; σ is the autopilot's
# estimated action noise):

fit = res.fits["active_inferred.replan"]
for name, p in fit["parameters"].items():
    print(f"{name:22s} {p['value']:8.4f} ± {p['std']:.4f}   (true {fit['truth'][name]['value']})")
print(f"σ = {fit['sigma']['autopilot']:.4f} (true 0.05)")
for model, m in res.metrics.items():
    est = m["estimates"]["autopilot"]
    print(f"{model:16s} human's cost {m['total_cost']['human']:9.1f}   steps to θ* {est['steps_to_reach']}"
          f"   Σ|θ̂ − θ*|² {est['cumulative_squared_error']:8.1f}")

# %%
# The same fit from a saved run: any run's observed states and controls are enough.

again = intentdemo.fit("h2_lunar_lander", res.runs["passive"])
print({k: round(v["value"], 4) for k, v in again.parameters.items()}, "identifiable:",
      again.diagnostics["identifiable"])

# %%
fig, ax = plt.subplots(figsize=(7, 3.5))
for model, style in (("passive", ":"), ("active", "--"), ("active_inferred", "-"), ("active_oracle", "-.")):
    run = res.runs[model]
    ax.plot(run.t, run.estimate["autopilot"].mean["x_goal"], style, label=model)
run = res.runs["active"]
ax.plot(run.t, run.theta_true[:, 0], "k", lw=0.8, label="θ*")
ax.axvline(10 * 0.2, color="0.6", lw=0.8)
ax.text(10 * 0.2, 2, " fit + re-plan", color="0.4", fontsize=8)
ax.set(xlabel="time [s]", ylabel="autopilot's estimate θ̂ [m]", title="a wrong learner model, then inferred")
ax.legend(fontsize=8)
fig.tight_layout()
fig.savefig("07_infer_the_learner.png", dpi=100)
assert np.isfinite(fit["log_likelihood"])
