# %% [markdown]
# # 8. Hard constraints: a collision a soft cost lets happen, prevented
#
# Two cars and a pedestrian at an intersection (the shipped `intersection` scenario, 14 states):
# car 1 drives north, car 2 east, and at their desired speeds both reach the crossing at
# t ≈ 1.75 s. A *soft* collision cost w·exp(−d²/r²) in every player's cost (``hard_distance:
# false``, ``collision_weight: w``) only makes a collision expensive; the *hard* constraint
# `sc.constraint("distance 1-2", 2² − ‖p₁ − p₂‖², when="both")` forbids it. The constrained game
# is solved by the augmented-Lagrangian iLQGames (docs/constraints.md): the AL feedback
# equilibrium at its final penalties μ, every constraint met to `constraint_tolerance` (10⁻⁴).

# %%
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from intentdemo import load_scenario
from intentdemo.games.equilibrium import GameOptions, solve_game

options = GameOptions(initial_step=0.5, initial_penalty=100.0)   # the shipped config's
versions = {"soft cost (w = 10)": {"hard_distance": False, "collision_weight": 10.0},
            "hard constraint": {}}
solved = {}
for label, parameters in versions.items():
    scenario = load_scenario("intersection", parameters)
    solved[label] = solve_game(scenario, options=options).result
    r = solved[label]
    gap = np.linalg.norm(r.X[:, 0:2] - r.X[:, 5:7], axis=1)
    print(f"{label:>20}: {r.status}, closest approach of the cars {gap.min():.3f} m at "
          f"t = {np.argmin(gap) * scenario.dt:.1f} s")

# %% [markdown]
# With the soft cost the cars pass 8 cm apart (a heavier weight, w = 100, makes the
# unconstrained iLQGames diverge instead). With the constraint they keep exactly 2 m: the
# distance constraint is active at the crossing, and its multipliers λ (the "price" each
# player pays for it; the variational equilibrium gives every player the same) are positive
# there and zero elsewhere.

# %%
hard = solved["hard constraint"]
print(f"largest violation {hard.max_violation:.1e}; active constraints:",
      ", ".join(f"{c.name} ({len(c.active_steps)} steps)" for c in hard.constraints if c.active_steps))
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
t = np.arange(hard.X.shape[0]) * scenario.dt
circle = np.linspace(0, 2 * np.pi, 60)
for (label, r), color in zip(solved.items(), ("tab:red", "tab:blue")):
    gap = np.linalg.norm(r.X[:, 0:2] - r.X[:, 5:7], axis=1)
    k = int(np.argmin(gap))                          # the closest approach
    for car, (ix, iy) in (("car 1", (0, 1)), ("car 2", (5, 6))):
        ax1.plot(r.X[:, ix], r.X[:, iy], color=color, lw=0.8, alpha=0.5)
        ax1.plot(r.X[k, ix] + np.cos(circle), r.X[k, iy] + np.sin(circle), color=color,
                 label=f"{label}: the cars at t = {t[k]:.1f} s" if car == "car 1" else None)
    ax2.plot(t, gap, color=color, label=label)
ax1.set(xlim=(-3, 6), ylim=(-5, 3), aspect="equal", xlabel="x [m]", ylabel="y [m]",
        title="closest approach (circles of radius 1 m)")
ax1.legend(fontsize=7, loc="upper left")
ax2.axhline(2.0, color="k", ls=":", label="minimum distance 2 m")
ax2.set(xlabel="t [s]", ylabel="distance car 1 – car 2 [m]", title="the cars' distance")
ax2.legend(fontsize=8)
fig.tight_layout()
fig.savefig("08_constraints.png", dpi=100)
