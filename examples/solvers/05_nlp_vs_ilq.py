"""
5. The exact NLP against the iLQ approximation
==============================================

Step 2 of Algorithm 1 for a nonlinear game is player 1's optimal control problem over
z = (x, belief, θ*). iLQR solves it by successive LQ approximations; the same problem can also be
written as a multiple-shooting NLP (decision variables z_0..z_T and u¹_0..u¹_{T−1}, the belief
system as equality constraints) and solved by Ipopt. Warm-starting Ipopt from iLQR (its
trajectory, and its costates ∇V_t as multipliers) is the toolbox's design; here we measure how
close iLQR was and how much the warm start saves, on the furniture-moving game (θ* = 1.1).
"""

# %%
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from intentdemo.studies.compare import run_comparison
from intentdemo.experiment.config import load_config

cfg = load_config("h4_furniture_theta_1.1")                 # a shipped config, by name
cfg.compare.closed_loop = []
c = run_comparison(cfg)
print(f"iLQR: objective {c.ilq.cost:.10g}, {c.ilq.iterations} iterations, {c.ilq.time_s * 1e3:.1f} ms")
for start, r in c.nlp.items():
    print(f"NLP {start:>16}: objective {r.cost:.10g}, {r.iterations:3d} Ipopt iterations, "
          f"{r.time_s * 1e3:6.1f} ms, {r.status}")

# %%
# The objectives agree to solver tolerance when iLQR found the same local optimum; the warm start
# needs far fewer Ipopt iterations than the cold one.

best = c.nlp[c.best]
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.2))
t = range(c.scenario.horizon + 1)
ax1.plot(t, c.ilq.X[:, 2], label="iLQR")
ax1.plot(t, best.X[:, 2], "--", label=f"NLP ({c.best})")
ax1.set(xlabel="step", title="table angle ψ")
ax2.plot(range(c.scenario.horizon), c.ilq.U[:, 0], label="iLQR")
ax2.plot(range(c.scenario.horizon), best.U[:, 0], "--", label="NLP")
ax2.set(xlabel="step", title="human's control u¹_x")
ax1.legend()
fig.tight_layout()
fig.savefig("05_nlp_vs_ilq.png", dpi=100)
