"""Iterative LQ games (Fridovich-Keil et al., 2020) on an :class:`ILQProblem` with N players.

Each iteration: LQ approximation along the nominal (exact Jacobians of the discrete map the
simulator runs, exact cost Hessians with their cross terms, optional +εI regularisation of Q and
of each player's own control block), the coupled Riccati recursion, and a rollout of
u = ū − P(x − x̄) − ε α. The step ε starts at ``initial_step`` and is multiplied by
``step_decrease`` until the rollout is finite and stays within ``trust_region`` (L∞ change of
the state at every knot). Stopping criteria, in this order:

* converged — the accepted step changed no state by more than ``tolerance`` (L∞ over all knots);
* line search failed — no step in ``max_backtracking`` halvings was acceptable (nominal kept);
* iteration limit — ``max_iterations`` reached.

For an LQ game the first iteration lands on the exact feedback Nash equilibrium and the second
confirms it (its step is zero). The returned policy is u = ū − P(x − x̄) about the final nominal,
whose rollout from x₀ reproduces that nominal exactly.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import SolverError
from ..policy import AffinePolicy
from .problem import ILQProblem
from .riccati import lq_feedback_nash


@dataclass
class ILQGamesOptions:
    """Solver settings (every field is a YAML key under ``solver.game``)."""

    max_iterations: int = 100          #: iteration limit
    tolerance: float = 1e-6            #: converged when max_t ‖x_t − x̄_t‖∞ < tolerance
    initial_step: float = 1.0          #: first feed-forward scale ε of each line search
    step_decrease: float = 0.5         #: ε ← step_decrease·ε on a rejected step
    max_backtracking: int = 30         #: rejected steps allowed per iteration
    trust_region: float = float("inf") #: reject a step if a state moves more than this (L∞)
    state_regularization: float = 0.0  #: εI added to every player's Q (non-convex costs)
    control_regularization: float = 0.0  #: εI added to every player's own R block
    verbose: bool = False              #: print one line per iteration


@dataclass
class ILQGamesResult:
    policy: AffinePolicy
    X: np.ndarray
    U: np.ndarray
    costs: np.ndarray
    converged: bool
    status: str
    iterations: int
    time_s: float
    history: list = field(default_factory=list)


def regularize(lq: dict, sizes: list[int], state_reg: float, control_reg: float) -> dict:
    """Add εI to each cost's Q (all t) and to each player's own control block of R."""
    if state_reg == 0 and control_reg == 0:
        return lq
    lq = dict(lq)
    n = lq["Q"].shape[-1]
    lq["Q"] = lq["Q"] + state_reg * np.eye(n)
    R = lq["R"].copy()
    start = 0
    for i, mi in enumerate(sizes):
        R[:, i, start:start + mi, start:start + mi] += control_reg * np.eye(mi)
        start += mi
    lq["R"] = R
    return lq


def ilqgames(problem: ILQProblem, x0: np.ndarray, options: ILQGamesOptions | None = None, *,
             U0: np.ndarray | None = None, params: np.ndarray | None = None,
             linearization: ILQProblem | None = None) -> ILQGamesResult:
    """Solve for a (local) feedback Nash equilibrium from x₀.

    ``U0`` warm-starts the nominal controls (default zeros: the zero-control rollout).
    ``linearization`` optionally supplies a different model for the LQ step (e.g. the
    Euler-discretised Jacobians of a benchmark); rollouts always use ``problem``.
    """
    opt = options or ILQGamesOptions()
    T, n, m = problem.horizon, problem.n, problem.m
    sizes = problem.control_sizes
    Pm = problem.zero_parameters() if params is None else params
    lin = linearization or problem
    t0 = time.perf_counter()
    U = np.zeros((T, m)) if U0 is None else np.asarray(U0, float).reshape(T, m)
    zeros_P = np.zeros((T, m, n))
    X, U = problem.rollout(x0, U, np.zeros((T + 1, n)), zeros_P, np.zeros((T, m)), Pm)
    if not np.all(np.isfinite(X)):
        raise SolverError(f"{problem.name}: the initial rollout is not finite")
    history, status, converged, P = [], "iteration limit", False, zeros_P
    it = 0
    for it in range(1, opt.max_iterations + 1):
        lq = regularize(lin.lq_approximation(X, U, Pm), sizes, opt.state_regularization,
                        opt.control_regularization)
        sol = lq_feedback_nash(lq, sizes)
        step = opt.initial_step
        for _ in range(opt.max_backtracking + 1):
            Xn, Un = problem.rollout(x0, U, X, sol.P, step * sol.alpha, Pm)
            change = np.max(np.abs(Xn - X)) if np.all(np.isfinite(Xn)) else np.inf
            if change <= opt.trust_region:
                break
            step *= opt.step_decrease
        else:
            status = "line search failed"
            break
        X, U, P = Xn, Un, sol.P
        costs = problem.costs(X, U, Pm)
        history.append(dict(iteration=it, step=step, change=float(change), costs=costs.tolist()))
        if opt.verbose:
            print(f"  iLQGames {it:3d}  step {step:8.4f}  change {change:10.3e}  costs "
                  + " ".join(f"{c:12.5f}" for c in costs))
        if change < opt.tolerance:
            status, converged = "converged", True
            break
    return ILQGamesResult(AffinePolicy(X[:T].copy(), U.copy(), P.copy()), X, U,
                          problem.costs(X, U, Pm), converged, status, it,
                          time.perf_counter() - t0, history)
