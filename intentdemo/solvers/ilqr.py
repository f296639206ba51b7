"""Iterative LQR for one player (player 1's demonstration problem) on an :class:`ILQProblem`.

Each iteration: LQ approximation along the nominal, the Riccati recursion with one player
(time-varying LQR) with Levenberg–Marquardt regularisation μI on the control Hessian, and a
backtracking line search u = ū − K(z − z̄) − ε k that accepts the first ε whose rollout lowers the
cost. μ shrinks after a success and grows after a failure. Stopping criteria:

* converged — the relative cost decrease of an accepted step is below ``tolerance``, or the
  feed-forward k is below ``step_tolerance`` (nothing left to improve);
* line search failed — no ε lowered the cost even at the largest μ (nominal kept);
* iteration limit.

For an LQ problem (linear z dynamics, quadratic cost) the first iteration with ε = 1, μ = 0 is
the exact LQR solution, and the returned law u = ū − K(z − z̄) is exact for every z.
The value gradients ζ_t = ∇V_t(z̄_t) are returned: they are the costates used to warm-start
the NLP's multipliers.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..io.errors import SolverError
from ..io.log import IterationTable, solver_logger, summary
from .constraints import refuse_constraints
from .policy import AffinePolicy
from .problem import ILQProblem
from .result import SolverResult, initial_controls
from .lq.riccati import lq_feedback_nash


#: iLQR's (and box-iLQR's) iteration table: accepted cost, step ε, relative cost decrease, μ
ITERATION_COLUMNS = [("iter", 5, "d"), ("cost", 18, ".10e"), ("step", 10, ".4f"),
                     ("decrease", 11, ".3e"), ("ureg", 9, ".1e")]


@dataclass
class ILQROptions:
    """Solver settings (every field is a YAML key under ``solver.demonstration``)."""

    max_iterations: int = 200          #: iteration limit
    tolerance: float = 1e-10           #: converged when (J − J⁺)/max(1, |J|) < tolerance
    step_tolerance: float = 1e-9       #: converged when max |k| < step_tolerance
    max_backtracking: int = 20         #: halvings of ε per iteration
    regularization: float = 0.0        #: initial μ (μI added to the control Hessian)
    regularization_max: float = 1e8    #: give up when μ exceeds this
    verbose: bool = False              #: log the iteration table (logger intentdemo.ilqr at DEBUG)


@dataclass(kw_only=True)
class ILQRResult(SolverResult):
    """``cost`` is the single cost; the policy is the (time-varying LQR) feedback law."""

    policy: AffinePolicy               #: u = ū − K(z − z̄) with the gains at the final nominal
    costates: np.ndarray               #: (T+1, n): ζ_t = ∇V_t at the nominal


@dataclass
class Direction:
    """One backward pass: the law u = ū − P(x − x̄) − ε α with the costates ζ_t = ∇V_t, and
    ``predicted`` = ΔV, the LQ model's cost change of the full step (None if not computed)."""

    P: np.ndarray
    alpha: np.ndarray
    costates: np.ndarray
    predicted: float | None = None


@dataclass
class Descent:
    """What :func:`descend` ends with: the nominal, its cost, the stopping status and the
    direction (gains) of the last backward pass."""

    X: np.ndarray
    U: np.ndarray
    cost: float
    converged: bool
    status: str
    reason: str
    iterations: int
    history: list
    direction: Direction | None

    def result(self, t0: float) -> ILQRResult:
        """The solver's result (started at ``t0``): the law u = ū − P(x − x̄) about the nominal."""
        d, T = self.direction, len(self.U)
        return ILQRResult(X=self.X, U=self.U, cost=self.cost, converged=self.converged,
                          status=self.status, reason=self.reason, iterations=self.iterations,
                          time_s=time.perf_counter() - t0, history=self.history,
                          policy=AffinePolicy(self.X[:T].copy(), self.U.copy(), d.P.copy()),
                          costates=d.costates.copy())


#: backward(lq, ū, μ, previous direction or None) -> Direction, or None where it fails at this μ
BackwardPass = Callable[[dict, np.ndarray, float, "Direction | None"], "Direction | None"]


def descend(problem: ILQProblem, x0, X, U, params, opt: ILQROptions, backward: BackwardPass,
            table: IterationTable, *, bounds: dict | None = None,
            exact_final_gains: bool = False) -> Descent:
    """The iLQR iteration shared by :func:`solve_ilqr` and :func:`.box_ilqr.solve_box_ilqr`:
    backward pass, backtracking line search over ε, Levenberg–Marquardt μ and the stopping
    criteria of the module docstring (and, where the pass predicts ΔV, converged when
    −ΔV/max(1, |J|) < ``tolerance`` at μ = 0). The forward pass is the problem's rollout (clipped
    to ``bounds``). After convergence by cost decrease the gains are recomputed at the final
    nominal, from μ = 0 if ``exact_final_gains`` else from the current μ, growing μ until a pass
    succeeds."""
    bounds = bounds or {}
    J = float(problem.costs(X, U, params)[0])
    if not (np.isfinite(J) and np.all(np.isfinite(X))):
        raise SolverError(f"{problem.name}: the cost of the initial rollout is not finite")
    mu, history, status, converged = opt.regularization, [], "iteration limit", False
    reason = f"iteration limit {opt.max_iterations} reached"
    d, it = None, 0
    for it in range(1, opt.max_iterations + 1):
        lq = problem.lq_approximation(X, U, params)
        accepted = False
        while not accepted:
            d = backward(lq, U, mu, d)
            if d is not None:
                if np.max(np.abs(d.alpha)) < opt.step_tolerance:
                    status, converged = "converged", True
                    reason = (f"converged at iteration {it}: feed-forward max|k| = "
                              f"{np.max(np.abs(d.alpha)):.2e} < step_tolerance {opt.step_tolerance:g}")
                    break
                if d.predicted is not None and mu == 0 \
                        and -d.predicted / max(1.0, abs(J)) < opt.tolerance:
                    status, converged = "converged", True
                    reason = (f"converged at iteration {it}: the LQ model's relative decrease of "
                              f"the full step {-d.predicted / max(1.0, abs(J)):.2e} < tolerance "
                              f"{opt.tolerance:g}")
                    break
                step = 1.0
                for _ in range(opt.max_backtracking + 1):
                    Xn, Un = problem.rollout(x0, U, X, d.P, step * d.alpha, params, **bounds)
                    Jn = float(problem.costs(Xn, Un, params)[0]) if np.all(np.isfinite(Xn)) \
                        else np.inf
                    if np.isfinite(Jn) and Jn < J:
                        accepted = True
                        break
                    step *= 0.5
            if not accepted:
                mu = max(10 * mu, 1e-6)
                if mu > opt.regularization_max:
                    status = "line search failed"
                    reason = (f"line search failed at iteration {it}: no step lowered the cost "
                              f"{J:.9e}, even with regularisation μ up to {opt.regularization_max:g}")
                    break
        if converged or not accepted:
            break
        decrease = (J - Jn) / max(1.0, abs(J))
        X, U, J = Xn, Un, Jn
        mu = mu / 10 if mu > 1e-6 else 0.0
        history.append(dict(iteration=it, cost=J, step=step, regularization=mu))
        table.row(it, J, step, decrease, mu)
        if decrease < opt.tolerance:
            status, converged = "converged", True
            reason = (f"converged at iteration {it}: relative cost decrease {decrease:.2e} < "
                      f"tolerance {opt.tolerance:g}")
            lq, previous, d = problem.lq_approximation(X, U, params), d, None
            mu = 0.0 if exact_final_gains else mu
            while d is None and mu <= opt.regularization_max:
                d = backward(lq, U, mu, previous)
                mu = max(10 * mu, 1e-6) if d is None else mu
            break
    return Descent(X, U, J, converged, status, reason, it, history, d)


@dataclass
class Start:
    """What both iLQR solvers set up before :func:`descend`: options, log, iteration table,
    parameters, the initial rollout (X, U) and the start time."""

    opt: ILQROptions
    log: object
    table: IterationTable
    params: np.ndarray
    X: np.ndarray
    U: np.ndarray
    t0: float


def start(problem: ILQProblem, x0, *, params, init, options: ILQROptions | None, solver: str,
          logger: str, title: str, bounds: dict | None = None) -> Start:
    """Check that ``problem`` has one player, and roll out the initial controls (clipped to
    ``bounds`` if given) with the parameters (T, n_p) (default: zero)."""
    if problem.n_costs != 1 or len(problem.control_sizes) != 1:
        raise SolverError(f"{problem.name}: {solver} solves single-player problems; use "
                          "solve_ilqgames for games")
    refuse_constraints(problem, solver,
                       "intentdemo.solvers.augmented_lagrangian.solve_constrained_ilqr")
    opt = options or ILQROptions()
    log = solver_logger(logger, opt.verbose)
    table = IterationTable(log, f"{title} {problem.name}", ITERATION_COLUMNS)
    T, n, m = problem.horizon, problem.n, problem.m
    params = problem.zero_parameters() if params is None else \
        np.asarray(params, float).reshape(T, problem.n_p)
    t0 = time.perf_counter()
    U = initial_controls(init, T, m, problem.name)
    X, U = problem.rollout(x0, U, np.zeros((T + 1, n)), np.zeros((T, m, n)), np.zeros((T, m)),
                           params, **(bounds or {}))
    return Start(opt, log, table, params, X, U, t0)


def solve_ilqr(problem: ILQProblem, x0: np.ndarray, *, params: np.ndarray | None = None,
               init=None, options: ILQROptions | None = None) -> ILQRResult:
    """Minimise the problem's single cost from x₀ (the convention of :mod:`.result`;
    ``params``: (T, n_p), ``init``: nominal controls or a previous result)."""
    setup = start(problem, x0, params=params, init=init, options=options, solver="solve_ilqr",
              logger="ilqr", title="iLQR")
    m = problem.m

    def riccati(lq, U, mu, previous):
        """The compiled one-player Riccati recursion with μI added to the control Hessian."""
        try:
            lq_mu = dict(lq, R=lq["R"] + mu * np.eye(m)) if mu > 0 else lq
            sol = lq_feedback_nash(lq_mu, [m], jit=problem.jit, fast_math=problem.fast_math)
        except SolverError:
            return None
        return Direction(sol.P, sol.alpha, sol.zeta[:, 0, :])

    run = descend(problem, x0, setup.X, setup.U, setup.params, setup.opt, riccati, setup.table,
                  exact_final_gains=True)
    if run.direction is None:
        raise SolverError(f"{problem.name}: iLQR could not compute a feedback law ({run.reason})")
    summary(setup.log, f"iLQR {problem.name}", run.reason, time.perf_counter() - setup.t0)
    return run.result(setup.t0)
