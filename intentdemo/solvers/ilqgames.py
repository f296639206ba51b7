"""Iterative LQ games (Fridovich-Keil et al., 2020) on an :class:`ILQProblem` with N players.

Each iteration: LQ approximation along the nominal (exact Jacobians of the discrete map the
simulator runs, exact cost Hessians with their cross terms, optional +εI regularisation of Q and
of each player's own control block), the LQ game's equilibrium — feedback Nash (the coupled
Riccati recursion, :mod:`.lq.riccati`) or, with ``information="open_loop"``, open-loop Nash (the
coupled open-loop recursion, :mod:`.lq.open_loop`, whose gains are the feedback realisation of the
open-loop equilibrium) — and a rollout of u = ū − P(x − x̄) − ε α. The step ε starts at
``initial_step`` and is multiplied by ``step_decrease`` until the rollout is finite, stays
within ``trust_region`` (L∞ change of the state at every knot) and its LQ game is solvable (the
reference C++ solver's rule); the LQ game of an accepted candidate is the next iteration's.
Where full steps make the fixed-point iteration cycle (non-convex games, e.g. platooning with its
collision penalty, from some randomised starts), ``initial_step`` < 1 damps it. Stopping
criteria, in this order:

* converged — the accepted step's state change (L∞ over all knots), scaled to a full step
  (× initial_step / ε), is below ``tolerance``: a cut step does not fake convergence;
* line search failed — no step in ``max_backtracking`` reductions was acceptable (nominal kept);
* iteration limit — ``max_iterations`` reached.

``ILQGamesResult.reason`` says in words why the solver stopped. For an LQ game the first
iteration lands on the exact feedback (open-loop) Nash equilibrium and the second confirms it
(its step is zero). The open-loop fixed point (α = 0) is where every player's gradient of its cost
in its own control sequence, the others' sequences fixed, vanishes: the first-order conditions of
an OLNE, whatever the regularisation (which changes P, not the costate of α = 0). The returned
policy is u = ū − P(x − x̄) about the final nominal, whose rollout from x₀ reproduces that
nominal exactly; its gains are those of the LQ game that produced the last step
(at the previous nominal, within the tolerance of the final one when converged).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..io.errors import SolverError
from ..io.log import IterationTable, solver_logger, summary
from .constraints import refuse_constraints
from .lq.open_loop import check_open_loop_gains
from .policy import AffinePolicy
from .problem import INFORMATION, ILQProblem
from .result import SolverResult, initial_controls
from .lq.riccati import check_gains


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
    verbose: bool = False              #: log the iteration table (logger intentdemo.ilqgames at DEBUG)


@dataclass(kw_only=True)
class ILQGamesResult(SolverResult):
    """``cost`` is every player's total cost (N,); the policy is the FNE feedback law, or the
    feedback realisation of the OLNE (:mod:`.lq.open_loop`)."""

    policy: AffinePolicy               #: u = ū − P(x − x̄) with the gains of the last step
    information: str = "feedback"      #: the information structure solved for (feedback, open_loop)
    step: float = float("nan")         #: ε of the last iteration (line search failed: the smallest tried)
    residual: float = float("inf")     #: the last accepted step's state change scaled to a full step (L∞)


def solve_ilqgames(problem: ILQProblem, x0: np.ndarray, *, params: np.ndarray | None = None,
                   init=None, options: ILQGamesOptions | None = None,
                   linearization: ILQProblem | None = None,
                   information: str = "feedback") -> ILQGamesResult:
    """Solve for a (local) feedback Nash equilibrium from x₀ (the convention of :mod:`.result`),
    or with ``information="open_loop"`` for a (local) open-loop Nash equilibrium.

    ``init`` warm-starts the nominal controls (default zeros: the zero-control rollout).
    ``linearization`` optionally supplies a different model for the LQ step (e.g. the
    Euler-discretised Jacobians of a benchmark); rollouts always use ``problem``.

    The loop is lean: the nominals and gains live in the two slots of a
    :class:`~.problem.Workspace` bound to the compiled maps once, so an iteration is one
    backward pass and its rollouts with no argument passing; the costs are evaluated once at
    the end (per iteration only when the iteration table is logged, :mod:`~intentdemo.io.log`); the LQ game of the converged point is not
    solved (as in the reference C++ solver): the returned gains are those that produced the
    converged step, about the previous nominal (within the tolerance of the returned one).
    """
    refuse_constraints(problem, "solve_ilqgames",
                       "intentdemo.solvers.augmented_lagrangian.solve_constrained_ilqgames")
    if information not in INFORMATION:
        raise SolverError(f"{problem.name}: information={information!r} is not one of "
                          f"{', '.join(INFORMATION)}")
    opt = options or ILQGamesOptions()
    log = solver_logger("ilqgames", opt.verbose)
    title = f"iLQGames{'' if information == 'feedback' else ' (open loop)'} {problem.name}"
    table = IterationTable(log, title, [
        ("iter", 5, "d"), ("step", 10, ".4f"), ("change", 11, ".3e")]
        + [(f"J{i + 1}", 15, ".7e") for i in range(problem.n_costs)]
        + [("xreg", 9, ".1e"), ("ureg", 9, ".1e")])
    T, n, m = problem.horizon, problem.n, problem.m
    Pm = problem.zero_parameters() if params is None else params
    t0 = time.perf_counter()
    U = initial_controls(init, T, m, problem.name)
    X, U = problem.rollout(x0, U, np.zeros((T + 1, n)), np.zeros((T, m, n)), np.zeros((T, m)), Pm)
    if not np.all(np.isfinite(X)):
        raise SolverError(f"{problem.name}: the initial rollout is not finite")
    ws = problem.workspace(x0, Pm, opt.state_regularization, opt.control_regularization,
                           linearization, information)
    c = 0                                # the slot of the current nominal; 1 - c: the candidate
    ws.X[c][:], ws.U[c][:] = X, U
    ws.backward[c]()
    (check_gains if information == "feedback" else check_open_loop_gains)(
        ws.P[c], ws.alpha[c], f"{problem.name}: ")
    gains = c                            # the slot whose gains the returned policy uses
    history, status, converged, reason = [], "iteration limit", False, ""
    it, step, change, full_change, residual = 0, opt.initial_step, np.inf, np.inf, np.inf
    for it in range(1, opt.max_iterations + 1):
        step, accepted = opt.initial_step, False
        for _ in range(opt.max_backtracking + 1):
            ws.step[0] = step
            ws.rollout[c]()
            Xn = ws.X[1 - c]
            change = float(np.max(np.abs(Xn - ws.X[c]))) if np.isfinite(Xn).all() else np.inf
            if change <= opt.trust_region:
                full_change = change * opt.initial_step / step   # ≈ the change of a full step
                if full_change < opt.tolerance:                   # converged: no LQ game here
                    converged, gains, accepted = True, c, True
                    break
                ws.backward[1 - c]()
                if ws.finite_gains(1 - c):   # else the candidate's LQ game is singular: reject
                    gains, accepted = 1 - c, True
                    break
            step *= opt.step_decrease
        if not accepted:
            status = "line search failed"
            reason = (f"line search failed at iteration {it}: no step down to "
                      f"{step / opt.step_decrease:.2e} kept the rollout finite, within the trust "
                      f"region ({opt.trust_region}) and its LQ game solvable (nominal kept)")
            break
        c, residual = 1 - c, full_change
        history.append(dict(iteration=it, step=step, change=change))
        if table.enabled:
            costs = problem.costs(ws.X[c], ws.U[c], Pm)
            history[-1]["costs"] = costs.tolist()
            table.row(it, step, change, *costs, opt.state_regularization, opt.control_regularization)
        if converged:
            status = "converged"
            reason = (f"converged at iteration {it}: step {step:.3g} moved no state by more than "
                      f"{change:.2e} (≈ {full_change:.2e} for a full step < tolerance "
                      f"{opt.tolerance:g})")
            break
    if status == "iteration limit":
        reason = (f"iteration limit {opt.max_iterations} reached (last step {step:.3g} changed the "
                  f"state by {change:.2e}, ≈ {full_change:.2e} for a full step; tolerance "
                  f"{opt.tolerance:g})")
    X, U = ws.X[c].copy(), ws.U[c].copy()
    summary(log, title, reason, time.perf_counter() - t0)
    return ILQGamesResult(X=X, U=U, cost=problem.costs(X, U, Pm), converged=converged,
                          status=status, reason=reason, iterations=it,
                          time_s=time.perf_counter() - t0, history=history,
                          policy=AffinePolicy(X[:T].copy(), U.copy(), ws.P[gains].copy()),
                          information=information,
                          step=step / opt.step_decrease if status == "line search failed" else step,
                          residual=residual)
