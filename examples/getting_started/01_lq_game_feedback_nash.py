"""
1. An LQ game and its feedback Nash equilibrium
===============================================

The assistive lunar lander is a two-player LQ game: the human (player 1) pushes sideways
towards its landing target θ, the autopilot (player 2) brakes the descent, saves fuel and helps
steer towards the target. Appending θ to the state (θ⁺ = θ) makes each player's
feedback-Nash policy a feedback law in x̃ = (x, θ):

.. code-block:: text

    πⁱ_t(x; θ) = ūⁱ_t − Pⁱ_t (x̃ − x̃̄_t),    ∂πⁱ_t/∂θ = −Pⁱ_t[:, θ].

One pass of the coupled Riccati recursion solves the game for *every* θ.
"""

# %%
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from intentdemo import load_scenario
from intentdemo.games.equilibrium import game_problem, solve_game
from intentdemo.solvers.nash_check import unilateral_gains

scenario = load_scenario("lunar_lander")
game = solve_game(scenario)
print(f"iLQGames: {game.result.status} after {game.result.iterations} iterations "
      "(an LQ game is exact after the first; the second confirms a zero step)")

# %%
# **Is it a Nash equilibrium?** Freeze the autopilot's feedback law and let the human re-optimise
# alone (an LQR), and vice versa. Neither can gain.

x0 = np.concatenate([scenario.x0, scenario.theta_true])
for g in unilateral_gains(game_problem(scenario), game.policy, x0):
    name = scenario.players[g.player].name
    print(f"{name:>10}: equilibrium cost {g.equilibrium_cost:10.3f}, best response "
          f"{g.best_response_cost:10.3f}, relative gain {g.relative_gain:.1e}")

# %%
# **The θ-gain** ∂π¹/∂θ tells the autopilot how the human's thrust would change with the target:
# this is what the autopilot's estimator inverts.

K_theta = game.theta_gain(scenario, 0)[:, 0, 0]
t = np.arange(scenario.horizon) * scenario.dt
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.2))
ax1.plot(t, K_theta)
ax1.set(title="human: ∂π¹_t/∂θ", xlabel="time [s]")
X = game.result.X
ax2.plot(X[:, 0], X[:, 1], "o-", ms=2)
ax2.axvline(scenario.theta_true[0], ls="--", color="k")
ax2.set(title="equilibrium trajectory (complete information)", xlabel="px [m]", ylabel="py [m]")
fig.tight_layout()
fig.savefig("01_lq_game_feedback_nash.png", dpi=100)
