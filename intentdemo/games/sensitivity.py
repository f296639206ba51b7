"""∂π/∂θ of a converged complete-information equilibrium, three ways (``solver.game.theta_gain``).

The game is solved over x̃ = (x, θ) from x̃₀ = (x₀, θ̄). The equilibrium law at another θ, evaluated
at the nominal state x̄_t(θ̄), is πᵢ_t(x̄_t; θ) = ū_t(θ) + Pˣ_t(θ) (x̄_t(θ̄) − x̄_t(θ)), so its
θ-derivative at θ̄ is

    K_t = dū_t/dθ + Pˣ_t dx̄_t/dθ      (T, m, d), the joint control's θ-gain at (x̄_t, θ̄).

* ``lq`` — K_t = −P_t[:, θ], the θ-columns of the local LQ game's gains: the paper's (and the
  authors' code's) choice. Exact for LQ games; for nonlinear games it leaves out the dynamics'
  curvature weighted by the costates and the change of the other players' gains.
* ``implicit`` — the exact derivative of the iLQGames fixed point. A fixed point (X̄, Ū) of the
  iteration is a zero of the feed-forward α(x̃₀, U) of the LQ game about the rollout of U
  (every dependency live: Jacobians, Hessians, the Riccati recursion; regularised by the solve's
  ε, so it is the fixed point the solve converged to). By the implicit function theorem
  dU/dθ = −(∂α/∂U)⁻¹ ∂α/∂θ, solved with the game's time structure
  (:meth:`ILQProblem.fixed_point_tangent`, :mod:`.solvers.tangent`): one backward sweep of the
  tangent of the game's recursion (a Riccati-like recursion carrying ∂Z/∂x, ∂ζ/∂x and the
  tangent feedback K̂_t, in every direction of x̃₀ at once) and one forward sweep, compiled
  with ``jit`` like the backward pass. It holds at the nominal (x̄, θ̄) to the accuracy of the fixed point:
  ``ThetaGain.residual`` = max |α| there.
* ``implicit_gmres`` — the same linear system solved matrix-free by GMRES on CasADi forward
  derivatives of ``ILQProblem.regularized_feedforward`` (Jacobian-vector products),
  right-preconditioned by the iLQGames step itself (the closed-loop linear rollout
  δu = −v − Pδx): about as many products as iLQGames needed iterations, 5–8× the sweep's time.
  The fallback where the sweep stops on a singular step system (its error says so): the
  sweep eliminates δu step by step, GMRES needs only the whole system to be regular.
* ``fd`` — central differences of re-solves at θ̄ ± h (h = 1e-4·max(1, |θ̄_k|)), warm-started from
  Ū and converged to 1e-12: the reference (2d extra solves).

Under hard constraints the equilibrium is the fixed point of the last inner solve of the
augmented-Lagrangian loop: iLQGames on the augmented game at that solve's multipliers λ and
penalties μ (``ConstrainedGameResult.inner_problem``, ``inner_params``). Every method
differentiates that fixed point *with λ and μ fixed*: ``lq`` is −P_θ of the augmented LQ game
(the penalty curvature μ∇gᵀ∇g of the active constraints in it), ``implicit`` and
``implicit_gmres`` its exact tangent, ``fd`` re-solves of the augmented game (not of the outer
loop). As θ moves, an active constraint is then held by its penalty, to O(1/μ), not exactly: the
derivative of the KKT point with λ(θ) (the active constraints' linearisation kept exactly) is
not computed; it is the limit of these as μ → ∞.

Every method differentiates the equilibrium of the solve's information structure
(``ILQGamesResult.information``): for an open-loop Nash equilibrium the law is its feedback
realisation, ``lq`` reads its θ-columns (exact for LQ games, where the realisation is the OLNE
of every subgame), ``implicit`` and ``implicit_gmres`` differentiate the open-loop iteration's
fixed point (the tangent of the open-loop recursion, :mod:`~intentdemo.solvers.lq.tangent`, and
its feed-forward) and ``fd`` re-solves for the open-loop equilibrium.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from ..io.errors import SolverError
from ..solvers.ilqgames import ILQGamesResult, solve_ilqgames
from ..solvers.problem import ILQProblem

THETA_GAINS = ("lq", "implicit", "implicit_gmres", "fd")
FD_STEP = 1e-4          #: relative central-difference step of ``fd``
FD_TOLERANCE = 1e-12    #: iLQGames tolerance of the ``fd`` re-solves
KRYLOV_TOLERANCE = 1e-10  #: relative residual of the ``implicit_gmres`` linear solve


@dataclass
class ThetaGain:
    """K_t = ∂uₜ/∂θ of the joint control at (x̄_t, θ̄), and where and how it was obtained."""

    K: np.ndarray          # (T, m, d)
    method: str
    theta: np.ndarray      # θ̄, the intent the equilibrium was solved at
    residual: float        # implicit: max_t |α_t| at the nominal, its distance from a fixed point
    time_s: float
    products: int = 0      # Jacobian-vector products (implicit_gmres) or re-solves (fd)
    dU: np.ndarray | None = None  # implicit: dŪ/dθ (T, m, d), the tangent's θ-columns (a grid's predictor)


def theta_gain(problem: ILQProblem, result: ILQGamesResult, n: int, method: str = "lq",
               options=None) -> ThetaGain:
    """K of the equilibrium ``result`` of the game ``problem`` over x̃ = (x, θ), x of size n
    (a constrained result's: of its last inner solve, module docstring)."""
    if method not in THETA_GAINS:
        raise ValueError(f"theta_gain: unknown method '{method}' (use {', '.join(THETA_GAINS)})")
    t0 = time.perf_counter()
    problem, params = fixed_point_problem(problem, result)
    theta, residual, count, dU = result.X[0, n:].copy(), float("nan"), 0, None
    if method == "lq":
        K = -result.policy.P[:, :, n:]
    elif method == "implicit":
        K, dU, residual = _implicit(problem, params, result, n, _regularization(options))
    elif method == "implicit_gmres":
        K, count, residual = _implicit_gmres(problem, params, result, n, _regularization(options))
    else:
        K, count = _finite_differences(problem, params, result, n, options)
    return ThetaGain(np.ascontiguousarray(K), method, theta, residual, time.perf_counter() - t0, count,
                     dU)


def fixed_point_problem(problem: ILQProblem, result: ILQGamesResult) -> tuple[ILQProblem, np.ndarray]:
    """The problem and parameters whose iLQGames fixed point ``result`` is: ``problem`` itself, or
    with hard constraints the augmented-Lagrangian inner problem at its final multipliers and
    penalties."""
    if getattr(result, "inner_problem", None) is not None:
        return result.inner_problem, result.inner_params
    return problem, problem.zero_parameters()


def _regularization(options) -> tuple[float, float]:
    """The solve's ε (state, control): its fixed point is that of the regularised LQ games."""
    return (getattr(options, "state_regularization", 0.0),
            getattr(options, "control_regularization", 0.0))


def _implicit(problem: ILQProblem, params: np.ndarray, result: ILQGamesResult, n: int, eps):
    T = problem.horizon
    try:
        tangent = problem.fixed_point_tangent(result.X, result.U, params, *eps,
                                              information=result.information)
    except SolverError as err:
        raise SolverError(f"theta_gain implicit: {err} (solver.game.theta_gain: implicit_gmres "
                          "solves the same linear system by GMRES, fd by re-solves)") from err
    P = result.policy.P
    dU = tangent.dU[:, :, n:]
    K = dU + np.einsum("tij,tjk->tik", P[:, :, :n], tangent.dX[:T, :n, n:])
    return K, dU.copy(), float(np.max(np.abs(tangent.alpha)))


def _implicit_gmres(problem: ILQProblem, Pm: np.ndarray, result: ILQGamesResult, n: int, eps):
    T, nt, m = problem.horizon, problem.n, problem.m
    d = nt - n
    x0, U, params = result.X[0], result.U.T, np.ascontiguousarray(Pm.T)
    feedforward, forward = problem.regularized_feedforward(*eps, information=result.information)
    alpha, X = feedforward(x0, U, params)
    zero_p = np.zeros(params.shape)

    def jvp(dx0, dU):  # (∂α/∂x̃₀ dx̃₀ + ∂α/∂U dU, dX) at the nominal
        dalpha, dX = forward(x0, U, params, alpha, X, dx0, dU, zero_p)
        return np.asarray(dalpha).T, np.asarray(dX).T

    lq = problem.lq_approximation(result.X, result.U, Pm)
    A, B, P = lq["A"], lq["B"], result.policy.P

    def step(v):  # the iLQGames step's response to a feed-forward v: δu = −v − P δx
        v, dx, out = v.reshape(T, m), np.zeros(nt), np.empty((T, m))
        for t in range(T):
            out[t] = -v[t] - P[t] @ dx
            dx = A[t] @ dx + B[t] @ out[t]
        return out

    count = [0]

    def matvec(y):
        count[0] += 1
        return jvp(np.zeros(nt), step(y).T)[0].ravel()

    from scipy.sparse.linalg import LinearOperator, gmres   # (0.2 s to import: only when used)
    op = LinearOperator((T * m, T * m), matvec=matvec, dtype=float)
    K = np.empty((T, m, d))
    for k in range(d):
        e = np.zeros(nt)
        e[n + k] = 1.0
        rhs = -jvp(e, np.zeros((m, T)))[0].ravel()
        if not np.any(rhs):
            y, info = np.zeros_like(rhs), 0
        else:
            y, info = gmres(op, rhs, rtol=KRYLOV_TOLERANCE, atol=0.0, restart=min(200, T * m),
                            maxiter=20)
        if info != 0:
            raise SolverError(f"{problem.name}: theta_gain implicit_gmres: the linear solve for "
                              f"θ[{k}] did not converge (the fixed point is singular or "
                              "ill-conditioned in θ)")
        dU = step(y)
        dX = jvp(e, dU.T)[1]
        K[:, :, k] = dU + np.einsum("tij,tj->ti", P[:, :, :n], dX[:T, :n])
    return K, count[0], float(np.max(np.abs(np.asarray(alpha))))


def _finite_differences(problem: ILQProblem, params: np.ndarray, result: ILQGamesResult, n: int,
                        options):
    T, m = problem.horizon, problem.m
    x0, Xbar = result.X[0], result.X
    d = x0.size - n
    tight = dataclasses.replace(options, tolerance=FD_TOLERANCE,
                                max_iterations=max(options.max_iterations, 500), verbose=False)
    K = np.empty((T, m, d))
    for k in range(d):
        h = FD_STEP * max(1.0, abs(x0[n + k]))
        laws = []
        for sign in (1.0, -1.0):
            xs = x0.copy()
            xs[n + k] += sign * h
            res = solve_ilqgames(problem, xs, params=params, init=result.U, options=tight,
                                 information=result.information)
            if not res.converged:
                raise SolverError(f"{problem.name}: theta_gain fd: the re-solve at θ[{k}] "
                                  f"{'+' if sign > 0 else '−'} {h:g} did not converge ({res.reason})")
            laws.append(np.array([res.policy(t, np.concatenate([Xbar[t, :n], xs[n:]]))
                                  for t in range(T)]))
        K[:, :, k] = (laws[0] - laws[1]) / (2 * h)
    return K, 2 * d
