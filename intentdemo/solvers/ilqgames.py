"""Iterative LQ games (Fridovich-Keil et al., 2020) on an :class:`ILQProblem` with N players.

Each iteration: LQ approximation along the nominal (exact Jacobians of the discrete map the
simulator runs, exact cost Hessians with their cross terms, optional +εI regularisation of Q and
of each player's own control block), the coupled Riccati recursion, and a rollout of
u = ū − P(x − x̄) − ε α. The step ε starts at ``initial_step`` and is multiplied by
``step_decrease`` until the rollout is finite, stays within ``trust_region`` (L∞ change of
the state at every knot) and its LQ game is solvable (the reference C++ solver's rule); the
LQ game of an accepted candidate is the next iteration's. Where full steps make the fixed-point
iteration cycle (non-convex games, e.g. platooning with its collision penalty, from some
randomised starts), ``initial_step`` < 1 damps it. Stopping criteria, in this order:

* converged — the accepted step's state change (L∞ over all knots), scaled to a full step
  (× initial_step / ε), is below ``tolerance``: a cut step does not fake convergence;
* line search failed — no step in ``max_backtracking`` reductions was acceptable (nominal kept);
* iteration limit — ``max_iterations`` reached.

``ILQGamesResult.reason`` says in words why the solver stopped. For an LQ game the first
iteration lands on the exact feedback Nash equilibrium and the second confirms it (its step is
zero). The returned policy is u = ū − P(x − x̄) with the gains of the LQ game at the final
nominal, whose rollout from x₀ reproduces that nominal exactly.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..errors import SolverError
from ..policy import AffinePolicy
from .problem import ILQProblem
from .result import SolverResult, initial_controls


@dataclass
class ILQGamesOptions:
    """Solver settings (every field is a YAML key under ``solver.game``)."""

    max_iterations: int = 100          #: iteration limit
    tolerance: float = 1e-6            #: converged when a full step moves no state more than this
    initial_step: float = 1.0          #: first feed-forward scale ε of each line search
    step_decrease: float = 0.5         #: ε ← step_decrease·ε on a rejected step
    max_backtracking: int = 30         #: rejected steps allowed per iteration
    trust_region: float = float("inf") #: reject a step if a state moves more than this (L∞)
    state_regularization: float = 0.0  #: εI added to every player's Q (non-convex costs)
    control_regularization: float = 0.0  #: εI added to every player's own R block
    verbose: bool = False              #: print one line per iteration


@dataclass(kw_only=True)
class ILQGamesResult(SolverResult):
    """``cost`` is every player's total cost (N,); the policy is the FNE feedback law."""

    policy: AffinePolicy               #: u = ū − P(x − x̄) with the gains at the final nominal


def solve_ilqgames(problem: ILQProblem, x0: np.ndarray, *, params: np.ndarray | None = None,
                   init=None, options: ILQGamesOptions | None = None,
                   linearization: ILQProblem | None = None) -> ILQGamesResult:
    """Solve for a (local) feedback Nash equilibrium from x₀ (the convention of :mod:`.result`).

    ``init`` warm-starts the nominal controls (default zeros: the zero-control rollout).
    ``linearization`` optionally supplies a different model for the LQ step (e.g. the
    Euler-discretised Jacobians of a benchmark); rollouts always use ``problem``.
    """
    opt = options or ILQGamesOptions()
    T, n, m = problem.horizon, problem.n, problem.m
    Pm = problem.zero_parameters() if params is None else params
    lin = linearization or problem
    t0 = time.perf_counter()
    U = initial_controls(init, T, m, problem.name)
    zeros_P = np.zeros((T, m, n))
    X, U = problem.rollout(x0, U, np.zeros((T + 1, n)), zeros_P, np.zeros((T, m)), Pm)
    if not np.all(np.isfinite(X)):
        raise SolverError(f"{problem.name}: the initial rollout is not finite")

    def lq_game(X, U):  # LQ approximation + regularisation + Riccati in one compiled call
        return lin.feedback_nash(X, U, Pm, opt.state_regularization, opt.control_regularization)

    sol = lq_game(X, U)
    history, status, converged, reason = [], "iteration limit", False, ""
    it, full_change = 0, np.inf
    for it in range(1, opt.max_iterations + 1):
        step, sol_n = opt.initial_step, None
        for _ in range(opt.max_backtracking + 1):
            Xn, Un = problem.rollout(x0, U, X, sol.P, step * sol.alpha, Pm)
            change = np.max(np.abs(Xn - X)) if np.all(np.isfinite(Xn)) else np.inf
            if change <= opt.trust_region:
                try:
                    sol_n = lq_game(Xn, Un)
                    break
                except SolverError:      # the LQ game at the candidate is singular: reject it
                    sol_n = None
            step *= opt.step_decrease
        if sol_n is None:
            status = "line search failed"
            reason = (f"line search failed at iteration {it}: no step down to "
                      f"{step / opt.step_decrease:.2e} kept the rollout finite, within the trust "
                      f"region ({opt.trust_region}) and its LQ game solvable (nominal kept)")
            break
        X, U, sol = Xn, Un, sol_n
        full_change = change * opt.initial_step / step   # ≈ the change of a full step
        costs = problem.costs(X, U, Pm)
        history.append(dict(iteration=it, step=step, change=float(change), costs=costs.tolist()))
        if opt.verbose:
            print(f"  iLQGames {it:3d}  step {step:8.4f}  change {change:10.3e}  costs "
                  + " ".join(f"{c:12.5f}" for c in costs))
        if full_change < opt.tolerance:
            status, converged = "converged", True
            reason = (f"converged at iteration {it}: step {step:.3g} moved no state by more than "
                      f"{change:.2e} (≈ {full_change:.2e} for a full step < tolerance "
                      f"{opt.tolerance:g})")
            break
    if status == "iteration limit":
        reason = (f"iteration limit {opt.max_iterations} reached (last step {step:.3g} changed the "
                  f"state by {change:.2e}, ≈ {full_change:.2e} for a full step; tolerance "
                  f"{opt.tolerance:g})")
    return ILQGamesResult(X=X, U=U, cost=problem.costs(X, U, Pm), converged=converged,
                          status=status, reason=reason, iterations=it,
                          time_s=time.perf_counter() - t0, history=history,
                          policy=AffinePolicy(X[:T].copy(), U.copy(), sol.P.copy()))
