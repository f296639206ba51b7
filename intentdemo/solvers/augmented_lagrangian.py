"""Augmented-Lagrangian (AL) solvers for problems with hard constraints (:mod:`.constraints`).

An outer loop around an unconstrained solver — iLQGames (:func:`solve_constrained_ilqgames`)
or, for one player, iLQR / box iLQR (:func:`solve_constrained_ilqr`) — run on the problem's
augmented twin (:func:`~.constraints.augment`): solve it at the multipliers λ and penalties μ,
warm-started at the last nominal; evaluate g along the new nominal; λ ← λ⁺ (max(0, λ + μg) for
an inequality, λ + μg for an equality); for every constraint whose largest violation did not
fall below ``sufficient_decrease`` × its previous one, μ ← min(``penalty_scaling``·μ,
``penalty_max``); repeat. An inner iLQGames solve that did not converge changes neither λ nor
μ. If it was still contracting (its last :data:`CONTRACTING_WINDOW` state changes strictly
decreasing to the smallest of the solve: slow, as next to a barely convex active constraint,
whose curvature λ⁺ᵀ∇²g the Gauss–Newton terms leave out) it is resumed from its nominal; else
(on non-convex or switching constraints the full-step iteration can cycle) it is retried from
the same start with its line searches starting at ``damping`` × the step (down to
``min_initial_step``; below it the solve has failed). λ and μ are inputs of the augmented
problem's Functions, so every inner solve runs the same maps (built, and compiled with
``jit``, once). Stopping, in order:

* converged — the inner solve converged and no constraint is violated by more than
  ``constraint_tolerance``;
* infeasible — the outer iteration limit, or the penalty of the worst constraint is at
  ``penalty_max`` and its violation no longer decreases: the reason names that constraint, the
  step and component of its largest violation and whether any iterate was feasible;
* inner solve failed — an inner solve after the first raised (a singular LQ game at a large
  penalty) or did not converge at the smallest step: the last nominal is returned.

Which equilibrium (games). Player i minimises Jᵢ subject to every constraint it is subject to,
the others playing their feedback laws. At convergence the inner fixed point is stationary for
the augmented costs, whose gradients are those of the Lagrangians Jᵢ + Σ_c λᵢ⁺ᵀg_c, with g
feasible to tolerance and λ⁺ ≥ 0 complementary to g: the nominal satisfies each player's KKT
conditions with its own multipliers, the others' affine feedback laws fixed — a generalized
feedback Nash point in the local sense of iLQGames. A shared constraint has one multiplier per
player, but they start equal, have equal penalties and follow the same update from the same g,
so they stay equal: the result is the *variational* (normalized, Rosen's with equal weights)
generalized Nash equilibrium. The reason: the generalized equilibria of a shared constraint
form a continuum (any split of its price among the players), and the variational one is the
selection in which every player prices it equally — unique for monotone games (strongly convex
LQ ones), not a property of the solver's path.

Caveat: the multipliers are per step (open-loop prices, not functions of the state), and the
feedback gains are those of the augmented LQ game at the final μ: the penalty curvature
μ∇gᵀ∇g of active constraints (Gauss–Newton, :mod:`.constraints`) enters every player's gains.
In a feedback game the gains shape the nominal, so the equilibrium depends on the final
penalties, which the result reports. Measured on the LQ rendezvous game of the tests at fixed
μ: the nominal controls differ by 0.64 between μ = 10 and 100, and converge like 1/μ (0.11
between 10⁴ and 10⁵, 0.013 between 10⁵ and 10⁶) to the μ → ∞ equilibrium, whose laws keep the
active constraints' linearisation under deviations too. That penalty-free generalized feedback
equilibrium needs the constrained LQ game solved in the backward pass, not an AL term.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..io.errors import SolverError
from ..io.log import IterationTable, solver_logger, summary
from .box_ilqr import solve_box_ilqr
from .constraints import ConstraintReport, Multipliers, report
from .ilqgames import ILQGamesOptions, ILQGamesResult, solve_ilqgames
from .ilqr import ILQROptions, ILQRResult, solve_ilqr
from .problem import ILQProblem
from .result import SolverResult, initial_controls

#: an inner iLQGames solve that stopped at its iteration limit with its last this many state
#: changes strictly decreasing, the last the smallest of the solve, is contracting (slowly), not
#: cycling (a cycle through switching active sets contracts, jumps back and contracts again):
#: it is resumed, not damped
CONTRACTING_WINDOW = 10


@dataclass
class ALSettings:
    """The outer loop's settings (fields of both solvers' options; used only when the problem
    declares hard constraints)."""

    constraint_tolerance: float = 1e-4  #: hard constraints: converged (and a closed loop checked) when no max(0, g) or |g| exceeds this
    max_outer_iterations: int = 30     #: hard constraints: augmented-Lagrangian outer iteration limit
    initial_penalty: float = 1.0       #: hard constraints: the penalty μ of the first inner solve
    penalty_scaling: float = 10.0      #: hard constraints: μ ← penalty_scaling·μ for a constraint whose violation stalls
    penalty_max: float = 1e8           #: hard constraints: μ never grows beyond this
    sufficient_decrease: float = 0.25  #: hard constraints: a violation stalls unless it falls below this × the previous one


@dataclass
class ConstrainedGameOptions(ALSettings, ILQGamesOptions):
    """iLQGames' settings (those of every inner solve) and the outer loop's (fields in that
    order)."""

    damping: float = 0.5               #: hard constraints: an inner solve that cycled (did not converge) is retried with initial_step ← damping·initial_step
    min_initial_step: float = 0.1      #: hard constraints: ... but not below this step (then the inner solve has failed)


@dataclass
class ConstrainedILQROptions(ALSettings, ILQROptions):
    """iLQR's settings (those of every inner solve) and the outer loop's (fields in that
    order)."""


@dataclass(kw_only=True)
class ConstraintFields:
    """What a constrained solve adds to its solver's result."""

    constraints: list[ConstraintReport]  #: every constraint along the returned nominal
    max_violation: float               #: the largest of their violations
    feasible: bool                     #: max_violation ≤ constraint_tolerance
    multipliers: dict                  #: name → player → {"stage": (T, size), "terminal": (size,)}
    penalties: dict                    #: name → player → μ of the last inner solve
    outer_iterations: int
    inner_results: list                #: the inner solves' (status, iterations) in order
    inner_problem: object = None       #: the augmented problem of the last inner solve (at its
    #: terminal multipliers and penalties; None without constraints) ...
    inner_params: np.ndarray | None = None  #: ... and its per-step parameters (p_t, λ_t): the
    #: nominal (X, U) is that solve's fixed point (what the θ-gains differentiate, λ and μ fixed)


@dataclass(kw_only=True)
class ConstrainedGameResult(ILQGamesResult, ConstraintFields):
    """``cost``: the players' own costs Jᵢ (no AL terms); ``iterations``: all inner iterations;
    the policy: the feedback law of the last inner solve."""


@dataclass(kw_only=True)
class ConstrainedILQRResult(ILQRResult, ConstraintFields):
    """``cost``: the player's own cost (no AL terms); ``iterations``: all inner iterations; the
    policy and the costates: those of the last inner solve (costates of the augmented cost)."""


def solve_constrained_ilqgames(problem: ILQProblem, x0: np.ndarray, *,
                               params: np.ndarray | None = None, init=None,
                               options: ConstrainedGameOptions | None = None,
                               multipliers: dict | None = None, penalties: dict | None = None
                               ) -> ConstrainedGameResult:
    """A constrained (variational, generalized) feedback Nash equilibrium of the game from x₀
    (module docstring; the convention of :mod:`.result`; ``multipliers``, ``penalties``: the
    starting λ and μ, as a result holds them, default 0 and ``initial_penalty``). Without
    constraints: exactly :func:`.ilqgames.solve_ilqgames`'s result."""
    opt = options or ConstrainedGameOptions()
    inner_options = [opt]

    def retry(trial: ILQGamesResult) -> str | None:
        changes = [h["change"] for h in trial.history]
        last = changes[-CONTRACTING_WINDOW:]
        if len(last) == CONTRACTING_WINDOW and all(b < a for a, b in zip(last, last[1:])) \
                and last[-1] <= min(changes):
            return "resume"
        step = inner_options[0].initial_step * opt.damping
        if step < opt.min_initial_step:
            return None
        inner_options[0] = dataclasses.replace(inner_options[0], initial_step=step)
        return "restart"
    return _outer_loop(problem, x0, params, init, opt, "iLQGames", ConstrainedGameResult,
                       lambda pr, Pm, U: solve_ilqgames(pr, x0, params=Pm, init=U,
                                                        options=inner_options[0]),
                       retry=retry, start=(multipliers, penalties))


def solve_constrained_ilqr(problem: ILQProblem, x0: np.ndarray, *,
                           params: np.ndarray | None = None, init=None,
                           options: ConstrainedILQROptions | None = None, lower=None,
                           upper=None, multipliers: dict | None = None,
                           penalties: dict | None = None) -> ConstrainedILQRResult:
    """Minimise the single player's cost from x₀ subject to the problem's constraints (and the
    box lower ≤ u ≤ upper if given, by box iLQR; ``multipliers``, ``penalties``: the starting
    λ and μ, as a result holds them, default 0 and ``initial_penalty``). Without constraints:
    exactly :func:`.ilqr.solve_ilqr`'s (or :func:`.box_ilqr.solve_box_ilqr`'s) result."""
    opt = options or ConstrainedILQROptions()
    if lower is None and upper is None:
        def inner(pr, Pm, U):
            return solve_ilqr(pr, x0, params=Pm, init=U, options=opt)
    else:
        def inner(pr, Pm, U):
            return solve_box_ilqr(pr, x0, params=Pm, init=U, options=opt, lower=lower,
                                  upper=upper)
    bounds = {} if lower is None and upper is None else dict(lower=lower, upper=upper)
    return _outer_loop(problem, x0, params, init, opt, "iLQR", ConstrainedILQRResult, inner,
                       bounds, start=(multipliers, penalties))


def _outer_loop(problem: ILQProblem, x0, params, init, opt: ALSettings, title: str,
                result_type: type, inner: Callable, bounds: dict | None = None,
                retry: Callable | None = None, start: tuple = (None, None)
                ) -> SolverResult:
    """The outer loop of the module docstring, ``inner(augmented problem, its params, U)``
    being the unconstrained solve (``bounds``: the control bounds it clips rollouts to).
    ``retry(inner result)``: after an inner solve that did not converge, says how the same
    solve (λ and μ kept) goes on: "resume" from its nominal, "restart" from the same start
    (having prepared it), or None: the solve has failed. Without ``retry`` the loop continues
    from the nominal and updates λ and μ. ``start``: the starting (multipliers, penalties) or
    Nones."""
    T, n, m = problem.horizon, problem.n, problem.m
    Pm = problem.zero_parameters() if params is None else \
        np.asarray(params, float).reshape(T, problem.n_p)
    names = [c.name for c in problem.constraints]
    if not names:
        res = inner(problem, Pm, init)
        return result_type(**_fields(res), constraints=[], max_violation=0.0, feasible=True,
                           multipliers={}, penalties={}, outer_iterations=0,
                           inner_results=[(res.status, res.iterations)])
    t0 = time.perf_counter()
    log = solver_logger("augmented_lagrangian", getattr(opt, "verbose", False))
    table = IterationTable(log, f"AL {title} {problem.name}", [
        ("outer", 5, "d"), ("inner", 6, "d"), ("violation", 11, ".3e"), ("worst", 16, "s"),
        ("penalty", 9, ".1e")] + [(f"J{i + 1}", 15, ".7e") for i in range(problem.n_costs)])
    aug = problem.augmentation
    U = initial_controls(init, T, m, problem.name)
    X, U = problem.rollout(x0, U, np.zeros((T + 1, n)), np.zeros((T, m, n)), np.zeros((T, m)), Pm,
                           **(bounds or {}))
    if not np.all(np.isfinite(X)):
        raise SolverError(f"{problem.name}: the initial rollout is not finite")
    reports = report(problem.constraints, *problem.constraint_values(X, U, Pm),
                     opt.constraint_tolerance, f"{problem.name}: the initial rollout")
    lam = aug.start(opt.initial_penalty, *start)
    previous = np.full(len(names), np.inf)
    history, inner_results, ever_feasible = [], [], False
    res, status, reason, k = None, "", "", 0
    inner_problem = inner_params = None
    for k in range(1, opt.max_outer_iterations + 1):
        try:
            trial = inner(aug.at(lam), aug.params(Pm, lam), U)
        except SolverError as exc:
            if res is None:
                raise
            status = "inner solve failed"
            reason = f"the inner {title} solve of outer iteration {k} failed: {exc}"
            break
        res, X = trial, trial.X
        inner_problem, inner_params = aug.at(lam), aug.params(Pm, lam)
        inner_results.append((res.status, res.iterations))
        G, GT = problem.constraint_values(X, trial.U, Pm)
        reports = report(problem.constraints, G, GT, opt.constraint_tolerance,
                         f"{problem.name}: outer iteration {k}")
        violation = np.array([r.max_violation for r in reports])
        worst = int(np.argmax(violation))
        feasible = bool(violation[worst] <= opt.constraint_tolerance)
        ever_feasible |= feasible
        costs = np.atleast_1d(problem.costs(X, trial.U, Pm))
        history.append(dict(outer=k, inner_iterations=res.iterations, inner_status=res.status,
                            max_violation=float(violation[worst]), worst=names[worst],
                            penalty=float(lam.penalty.max()), costs=costs.tolist()))
        table.row(k, res.iterations, violation[worst], names[worst], lam.penalty.max(), *costs)
        if not res.converged and retry is not None:
            action = retry(trial)
            if action == "resume":
                U = trial.U         # λ and μ kept: the inner solve goes on from its nominal
            if action is not None:
                continue            # (restart: λ, μ and the start kept, the step damped)
            U = trial.U             # (the returned nominal is the last inner solve's)
            status = "inner solve failed"
            reason = (f"the inner {title} solve of outer iteration {k} did not converge, even "
                      "with its line searches started at the smallest step allowed")
            break
        U = trial.U
        lam_next = aug.update(lam, G, GT)
        if res.converged and feasible:
            lam, status = lam_next, "converged"
            reason = (f"converged at outer iteration {k}: the inner {title} solve converged and "
                      f"the largest violation {violation[worst]:.2e} ('{names[worst]}') ≤ "
                      f"constraint_tolerance {opt.constraint_tolerance:g}")
            break
        stalled = violation > np.maximum(opt.constraint_tolerance,
                                         opt.sufficient_decrease * previous)
        at_max = False
        for term in aug.terms:
            if stalled[term.constraint]:
                at_max |= term.constraint == worst and lam.penalty[term.penalty] >= opt.penalty_max
                lam_next.penalty[term.penalty] = min(opt.penalty_scaling
                                                     * lam.penalty[term.penalty], opt.penalty_max)
        lam, previous = lam_next, violation
        if at_max and not feasible:
            status = "infeasible"
            reason = (f"stopped at outer iteration {k}: the penalty of '{names[worst]}' is at "
                      f"penalty_max {opt.penalty_max:g} and its violation no longer decreases")
            break
    else:
        status = "iteration limit"
        reason = f"outer iteration limit {opt.max_outer_iterations} reached"
    violation = np.array([r.max_violation for r in reports])
    worst, feasible = reports[int(np.argmax(violation))], bool(violation.max()
                                                               <= opt.constraint_tolerance)
    converged = status == "converged"
    if not converged:
        where = f"step t = {worst.step}" + (f", component {worst.component}"
                                            if problem.constraints[names.index(worst.name)].size
                                            > 1 else "")
        verdict = ("feasible" if feasible else
                   f"not feasible: '{worst.name}' violated by {worst.max_violation:.3e} at {where}"
                   + ("" if ever_feasible else "; no iterate was ever feasible"))
        inner_state = "" if res is None or res.converged else \
            f"; the last inner solve: {res.reason}"
        reason = f"{reason}; the nominal is {verdict}{inner_state}"
        status = "infeasible" if not feasible and status != "inner solve failed" else status
    summary(log, f"AL {title} {problem.name}", reason, time.perf_counter() - t0)
    fields = _fields(res)
    fields.update(X=X, U=U, cost=problem.costs(X, U, Pm) if problem.n_costs > 1
                  else float(problem.costs(X, U, Pm)[0]),
                  converged=converged, status=status, reason=reason,
                  iterations=sum(its for _, its in inner_results),
                  time_s=time.perf_counter() - t0, history=history)
    return result_type(**fields, constraints=reports, max_violation=float(violation.max()),
                       feasible=feasible, multipliers=_by_name(aug, lam),
                       penalties=_penalties(aug, lam), outer_iterations=k,
                       inner_results=inner_results, inner_problem=inner_problem,
                       inner_params=inner_params)


def _fields(res: SolverResult) -> dict:
    return {f.name: getattr(res, f.name) for f in dataclasses.fields(res)}


def _by_name(aug, lam: Multipliers) -> dict:
    out: dict = {}
    for term in aug.terms:
        name = aug.base.constraints[term.constraint].name
        out.setdefault(name, {})[term.player] = aug.multipliers_of(lam, term)
    return out


def _penalties(aug, lam: Multipliers) -> dict:
    out: dict = {}
    for term in aug.terms:
        name = aug.base.constraints[term.constraint].name
        out.setdefault(name, {})[term.player] = float(lam.penalty[term.penalty])
    return out
