"""Step 1 of Algorithm 1: the complete-information feedback Nash game, solved over x̃ = (x, θ).

θ is appended to the state with constant dynamics θ⁺ = θ, so every player's policy is a feedback
law in x̃: πⁱ_t(x; θ) = ūⁱ_t − Pⁱ_t (x̃ − x̃̄_t), and ∂πⁱ/∂θ = −Pⁱ_t[:, θ] is read off the gains.
For an LQ game (linear f, costs quadratic in (x, u, θ)) this is exact for every x and θ: one
Riccati pass solves the game "for all intents". For a nonlinear game it is iLQGames' local
equilibrium at the nominal θ̄, and the policy at another θ is its first-order expansion around
(x̃̄_t, ū_t): exact in θ only where the converged game's gains do not depend on θ.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .policy import AffinePolicy
from .scenario import Scenario
from .solvers.ilqgames import ILQGamesOptions, ILQGamesResult, ilqgames
from .solvers.problem import ILQProblem


def game_problem(scenario: Scenario, horizon: int | None = None) -> ILQProblem:
    """The N-player problem over x̃ = (x, θ) with θ⁺ = θ and the players' declared costs."""
    xt = ca.vertcat(scenario.x, scenario.theta)
    return ILQProblem(
        x=xt, u=scenario.u, p=ca.SX(0, 1), x_next=ca.vertcat(scenario.x_next, scenario.theta),
        stage_costs=[p.stage_cost for p in scenario.players],
        terminal_costs=[p.terminal_cost for p in scenario.players],
        control_sizes=scenario.control_sizes, horizon=horizon or scenario.horizon,
        name=f"{scenario.name}_game")


@dataclass
class GameSolution:
    """The players' FNE feedback laws over x̃ = (x, θ) and the equilibrium trajectory at θ̄."""

    policy: AffinePolicy  # joint control u = (u¹, …, uᴺ) as a function of x̃
    theta: np.ndarray     # the nominal θ̄ the game was solved at
    result: ILQGamesResult

    def player_policy(self, scenario: Scenario, player: int) -> AffinePolicy:
        return self.policy.rows(scenario.control_slices()[player])

    def theta_gain(self, scenario: Scenario, player: int) -> np.ndarray:
        """∂πⁱ_t/∂θ = −Pⁱ_t[:, θ], shape (T, mᵢ, d)."""
        return -self.player_policy(scenario, player).P[:, :, scenario.n:]


def solve_game(scenario: Scenario, theta=None, x0=None, options: ILQGamesOptions | None = None,
               problem: ILQProblem | None = None) -> GameSolution:
    """Solve the complete-information game at θ̄ (default θ*) from x₀ (default the scenario's)."""
    theta = scenario.theta_true if theta is None else np.asarray(theta, float).ravel()
    x0 = scenario.x0 if x0 is None else np.asarray(x0, float).ravel()
    problem = problem or game_problem(scenario)
    result = ilqgames(problem, np.concatenate([x0, theta]), options)
    return GameSolution(result.policy, theta, result)
