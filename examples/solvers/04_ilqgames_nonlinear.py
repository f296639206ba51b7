"""
4. iLQGames on a nonlinear game: three-vehicle platooning
=========================================================

A human lead car (player 1) and two autonomous vehicles, each a unicycle
(ṗx = v cos ψ, ṗy = v sin ψ, ψ̇ = ω, v̇ = a). The AVs follow the human's lane and keep apart
(a smooth collision penalty); the human wants both AVs in its target lane θ*, which they do not
know. The game is not LQ, so step 1 of Algorithm 1 is *iterative*: linearise the RK4 map along
the nominal, quadraticise the costs, solve the LQ feedback-Nash game, roll out with a line
search, repeat until the trajectory stops moving.
"""

# %%
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from intentdemo import load_scenario
from intentdemo.games.equilibrium import game_problem, solve_game
from intentdemo.solvers.ilqgames import ILQGamesOptions
from intentdemo.solvers.nash_check import unilateral_gains

scenario = load_scenario("platooning", {"theta": [0.3]})
game = solve_game(scenario, options=ILQGamesOptions(initial_step=0.5, max_iterations=1000))
r = game.result
print(f"iLQGames: {r.status} after {r.iterations} iterations, {r.time_s * 1e3:.0f} ms")

# %%
# Each iteration's largest state change shrinks until it is below the tolerance (10⁻⁶): a fixed
# point of the iteration. At that point no player can do better alone, to first order — a *local*
# feedback Nash equilibrium, checked here by letting each player re-optimise (iLQR) against the
# others' frozen feedback laws.

x0 = np.concatenate([scenario.x0, scenario.theta_true])
for g in unilateral_gains(game_problem(scenario), game.policy, x0):
    print(f"{scenario.players[g.player].name:>6}: relative gain from deviating alone {g.relative_gain:.1e}")

# %%
# The θ-gains of the converged laws, ∂πʲ/∂θ = −Pʲ[:, θ], are first-order: the AVs' responses to
# another target lane are the linear expansion about this equilibrium.

fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.6))
ax1.semilogy([h["iteration"] for h in r.history], [h["change"] for h in r.history], "o-")
ax1.set(xlabel="iteration", title="max state change per iteration")
X = r.X
for i in range(3):
    ax2.plot(X[:, 4 * i], X[:, 4 * i + 1], label=scenario.players[i].name)
ax2.axvline(scenario.theta_true[0], ls="--", color="k", label="target lane θ*")
ax2.set(xlabel="lateral position px", ylabel="py", title="equilibrium (complete information)")
ax2.legend(fontsize=8)
fig.tight_layout()
fig.savefig("04_ilqgames_nonlinear.png", dpi=100)
