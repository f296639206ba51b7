"""Feedback-Nash check: can any player lower its own cost by re-optimising alone?

For player i, the others are frozen at their feedback laws uʲ_t = ūʲ_t − Pʲ_t(x − x̄_t); what is
left is a one-player problem in uⁱ, solved by iLQR (exactly, by LQR, for an LQ game) from the
equilibrium controls. At a (local) feedback Nash equilibrium no player gains: the relative gain
(Jⁱ_eq − Jⁱ_best)/max(1, |Jⁱ_eq|) is zero up to solver tolerance.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..policy import AffinePolicy
from .ilqr import ILQROptions, solve_ilqr
from .problem import ILQProblem


@dataclass
class UnilateralGain:
    player: int
    equilibrium_cost: float
    best_response_cost: float
    relative_gain: float
    converged: bool


def unilateral_problem(game: ILQProblem, player: int) -> ILQProblem:
    """Player ``player``'s optimal control problem against the others' feedback laws, whose data
    (AffinePolicy.flat() of the joint policy) is the per-step parameter p_t."""
    n, m = game.n, game.m
    start = sum(game.control_sizes[:player])
    stop = start + game.control_sizes[player]
    p = ca.SX.sym("policy", m * n + m + n)
    P = ca.reshape(p[:m * n], m, n)
    u_ref, x_ref = p[m * n:m * n + m], p[m * n + m:]
    u_feedback = u_ref - P @ (game.x - x_ref)
    v = ca.SX.sym(f"u{player + 1}", stop - start)
    u = ca.vertcat(u_feedback[:start], v, u_feedback[stop:])
    sub = lambda e: ca.substitute(e, game.u, u)  # noqa: E731
    return ILQProblem(game.x, v, p, sub(game.x_next), [sub(game.stage_costs[player])],
                      [game.terminal_costs[player]], [stop - start], game.horizon,
                      name=f"{game.name}_best_response_{player + 1}", jit=game.jit)


def unilateral_gains(game: ILQProblem, policy: AffinePolicy, x0: np.ndarray,
                     options: ILQROptions | None = None) -> list[UnilateralGain]:
    """Each player's best-response gain against the others' fixed laws in ``policy``."""
    X, U = game.rollout(x0, policy.u_ref, policy.x_ref, policy.P, np.zeros_like(policy.u_ref),
                        game.zero_parameters())
    J_eq = game.costs(X, U, game.zero_parameters())
    data = policy.flat()
    starts, out = np.cumsum([0] + list(game.control_sizes)), []
    for i in range(len(game.control_sizes)):
        br = solve_ilqr(unilateral_problem(game, i), x0, params=data,
                        init=U[:, starts[i]:starts[i + 1]],
                        options=options or ILQROptions(tolerance=1e-14))
        out.append(UnilateralGain(i, float(J_eq[i]), br.cost,
                                  (float(J_eq[i]) - br.cost) / max(1.0, abs(float(J_eq[i]))),
                                  br.converged))
    return out

