"""
3. LQ intent demonstration and the ρ2/ρ1 trade-off
==================================================

Player 1 now plans over z = (x, θ̂, θ*) with cost ρ1·c¹ + ρ2·‖θ̂ − θ*‖² (Algorithm 1).
For an LQ game with the gradient-MLE estimator the belief dynamics are linear, so the teaching
law π̄¹_t(z) = ū_t − K_t(z − z̄_t) comes from one time-varying LQR and is exact for every z.
Raising ρ2/ρ1 makes the human exaggerate its sideways thrust: the autopilot learns faster, and
the human pays more effort for it.
"""

# %%
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from intentdemo.experiment.config import ExperimentConfig
from intentdemo.experiment.pipeline import run_experiment

fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.2))
for rho2 in (0.0, 0.5, 2.0, 8.0):
    res = run_experiment(ExperimentConfig(scenario="lunar_lander", rho1=1.0, rho2=rho2,
                                          models=["active", "passive"]))
    act = res.runs["active"]
    ax1.plot(act.t, act.means[:, 0, 0], label=f"ρ2/ρ1 = {rho2}")
    ax2.plot(act.t[:-1], act.u[:, 0], label=f"ρ2/ρ1 = {rho2}")
    m = res.metrics["active"]
    print(f"ρ2 = {rho2}: steps to θ* {m['estimates']['autopilot']['steps_to_reach'][0]} "
          f"(passive {res.metrics['passive']['estimates']['autopilot']['steps_to_reach'][0]}), "
          f"human task cost {m['total_cost']['human']:.1f} "
          f"(passive {res.metrics['passive']['total_cost']['human']:.1f})")
pas = res.runs["passive"]
ax1.plot(pas.t, pas.means[:, 0, 0], "k:", label="passive")
ax2.plot(pas.t[:-1], pas.u[:, 0], "k:", label="passive")
ax1.set(xlabel="time [s]", title="autopilot's estimate θ̂ (θ* = 25)")
ax2.set(xlabel="time [s]", title="human's horizontal thrust u¹")
ax1.legend()
fig.tight_layout()
fig.savefig("03_lq_intent_demonstration.png", dpi=100)
