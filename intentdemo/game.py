"""Step 1 of Algorithm 1: the complete-information feedback Nash game, solved over x̃ = (x, θ).

θ is appended to the state with constant dynamics θ⁺ = θ, so every player's policy is a feedback
law in x̃: πⁱ_t(x; θ) = ūⁱ_t − Pⁱ_t (x̃ − x̃̄_t), and ∂πⁱ/∂θ = −Pⁱ_t[:, θ] is read off the gains.
For an LQ game (linear f, costs quadratic in (x, u, θ)) this is exact for every x and θ: one
Riccati pass solves the game "for all intents". For a nonlinear game it is iLQGames' local
equilibrium at the nominal θ̄, and the policy at another θ is the first-order expansion
πⁱ_t(x; θ̂) = ūⁱ_t − Pⁱ_t (x̃ − x̃̄_t) around (x̃̄_t, ū_t), the paper's (and the authors' code's)
construction. Where that expansion is exact, and where not (tests/test_ilqgames.py):

* exact for every x and θ: LQ games — the gains do not depend on the nominal;
* exact to first order (−P_θ = the derivative of the re-solved equilibrium law at x̄_t): games
  with linear dynamics in which no player's first-order conditions involve another player's
  nominal-dependent gain, e.g. non-quadratic costs where player 1's problem does not depend on
  the others (a one-player problem, iLQR);
* not exact, even to first order: nonlinear dynamics (the LQ step uses the Jacobians of f, not
  its curvature weighted by the costates) and non-quadratic costs coupled through the others'
  feedback gains (those gains enter each player's conditions and change with the nominal). Then
  −P_θ is the θ-gain of the local LQ game, not ∂π/∂θ of the nonlinear equilibrium: on the
  furniture game the finite-difference derivative of the re-solved law differs from it by up to
  68 % (θ* = 1.1) and 27 % (θ* = 0.3) of max |P_θ|, with the same sign at every step;
* beyond first order the expansion's error is O(|θ̂ − θ̄|²) in every case but the LQ one.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .policy import AffinePolicy
from .scenario import Scenario
from .solvers.ilqgames import ILQGamesOptions, ILQGamesResult, solve_ilqgames
from .solvers.compiled import jit_default
from .solvers.problem import ILQProblem


def game_problem(scenario: Scenario, horizon: int | None = None, jit: bool | None = None) -> ILQProblem:
    """The N-player problem over x̃ = (x, θ) with θ⁺ = θ and the players' declared costs
    (``jit``: compiled Functions; default ``$INTENTDEMO_JIT``)."""
    xt = ca.vertcat(scenario.x, scenario.theta)
    return ILQProblem(
        x=xt, u=scenario.u, p=ca.SX(0, 1), x_next=ca.vertcat(scenario.x_next, scenario.theta),
        stage_costs=[p.stage_cost for p in scenario.players],
        terminal_costs=[p.terminal_cost for p in scenario.players],
        control_sizes=scenario.control_sizes, horizon=horizon or scenario.horizon,
        name=f"{scenario.name}_game", jit=jit_default() if jit is None else jit)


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
    result = solve_ilqgames(problem, np.concatenate([x0, theta]), options=options)
    return GameSolution(result.policy, theta, result)
