"""Open-loop Nash equilibria: the LQ recursion against the stacked Pontryagin conditions of all
players (one dense linear system, written here in numpy), where open loop and feedback coincide
and where they do not, the nonlinear open-loop iLQGames on the three-player unicycle game with
its open-loop Nash check, and the errors where the open-loop equilibrium does not exist."""

import dataclasses
import re
import shutil

import casadi as ca
import numpy as np
import pytest

from intentdemo import SolverError, load_scenario
from intentdemo.games.equilibrium import game_problem
from intentdemo.model.scenario import scenario_module
from intentdemo.solvers.ilqgames import solve_ilqgames
from intentdemo.solvers.nash_check import verify_equilibrium
from intentdemo.solvers.lq.open_loop import (MAX_CONDITION, equilibrium_trajectory,
                                          lq_open_loop_nash)
from intentdemo.solvers.open_loop_check import (open_loop_conditions, open_loop_unilateral_gains,
                                                verify_open_loop_equilibrium)
from intentdemo.solvers.problem import ILQProblem
from intentdemo.solvers.lq.riccati import lq_feedback_nash

from reference import toy_game
from test_fast_path import cross_term_problem
from test_riccati import random_lq_game

needs_cc = pytest.mark.skipif(shutil.which("gcc") is None, reason="no C compiler")


def stacked_first_order_conditions(lq, sizes, x0):
    """The OLNE from x₀ as ONE dense linear system over every player's controls and costates:
    unknowns u_0..u_{T−1}, x_1..x_T and λᵢ_1..λᵢ_T for each player i; equations the dynamics
    x_{t+1} = A x_t + B u_t, each player's costates λᵢ_T = Qᵢ_T x_T + lᵢ_T,
    λᵢ_t = Qᵢ x_t + lᵢ + Sᵢᵀu_t + Aᵀλᵢ_{t+1} (t ≥ 1), and its stationarity in its own controls,
    rows(i) of Rᵢu_t + rᵢ + Sᵢx_t + Bᵀλᵢ_{t+1} = 0. Returns X (T+1, n), U (T, m), λ (N, T, n)
    (λ[i, t−1] = λᵢ_t)."""
    A, B, Q, l, R, r, S = (lq[k] for k in "A B Q l R r S".split())
    T, n, m = B.shape
    N, off = len(sizes), np.cumsum([0] + list(sizes))
    nu, nx = T * m, T * n
    size = nu + nx + N * nx
    H, b = np.zeros((size, size)), np.zeros(size)

    def u(t):
        return slice(t * m, (t + 1) * m)

    def x(t):                        # t = 1..T
        return slice(nu + (t - 1) * n, nu + t * n)

    def lam(i, t):                   # t = 1..T
        return slice(nu + nx + (i * T + t - 1) * n, nu + nx + (i * T + t) * n)

    def add_state(rows, t, coefficient):     # coefficient · x_t (x₀ is known: right-hand side)
        if t == 0:
            b[rows] -= coefficient @ x0
        else:
            H[rows, x(t)] += coefficient

    row = 0
    for t in range(T):
        rows = slice(row, row + n)
        H[rows, x(t + 1)] += np.eye(n)
        add_state(rows, t, -A[t])
        H[rows, u(t)] -= B[t]
        row += n
    for i in range(N):
        for t in range(1, T + 1):
            rows = slice(row, row + n)
            H[rows, lam(i, t)] += np.eye(n)
            H[rows, x(t)] -= Q[t, i]
            b[rows] += l[t, i]
            if t < T:
                H[rows, u(t)] -= S[t, i].T
                H[rows, lam(i, t + 1)] -= A[t].T
            row += n
        own = slice(off[i], off[i + 1])
        for t in range(T):
            rows = slice(row, row + sizes[i])
            H[rows, u(t)] += R[t, i][own]
            add_state(rows, t, S[t, i][own])
            H[rows, lam(i, t + 1)] += B[t][:, own].T
            b[rows] -= r[t, i][own]
            row += sizes[i]
    assert row == size
    z = np.linalg.solve(H, b)
    X = np.vstack([x0, z[nu:nu + nx].reshape(T, n)])
    return X, z[:nu].reshape(T, m), z[nu + nx:].reshape(N, T, n)


def relative(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


@pytest.mark.parametrize("jit", [False, pytest.param(True, marks=needs_cc)])
@pytest.mark.parametrize("sizes", [(1, 2), (2, 1, 2)])
def test_lq_olne_solves_the_stacked_first_order_conditions(sizes, jit):
    """Random games with coupled control costs Rᵢ, cross terms Sᵢ and linear terms lᵢ, rᵢ: the
    recursion's trajectory and costates λᵢ_t = Mᵢ_t x_t + mᵢ_t equal the dense solution."""
    rng = np.random.default_rng(10 + len(sizes))
    n, T = 4, 15
    lq = random_lq_game(rng, n, sizes, T)
    x0 = rng.normal(size=n)
    gains = lq_open_loop_nash(lq, list(sizes), jit=jit)
    X, U = equilibrium_trajectory(lq, gains, x0)
    Xr, Ur, lam = stacked_first_order_conditions(lq, sizes, x0)
    assert relative(X, Xr) < 1e-10 and relative(U, Ur) < 1e-10
    costates = np.einsum("tiab,tb->ita", gains.Z[1:], X[1:]) + gains.zeta[1:].transpose(1, 0, 2)
    assert relative(costates, lam) < 1e-10
    assert np.max(np.abs(gains.Z[1:-1] - gains.Z[1:-1].swapaxes(-1, -2))) > 1e-3  # Mᵢ not symmetric


def lq_problem(A, B, Qs, Rs, sizes, horizon=12, name="lq"):
    """An LQ ILQProblem: x⁺ = Ax + Bu, player i's stage cost ½xᵀQᵢx + ½uᵀRᵢu + 1ᵀx (terminal
    ½xᵀQᵢx)."""
    n, m = B.shape
    x, u = ca.SX.sym("x", n), ca.SX.sym("u", m)
    stage = [0.5 * ca.bilin(ca.DM(Q), x, x) + 0.5 * ca.bilin(ca.DM(R), u, u) + ca.sum1(x)
             for Q, R in zip(Qs, Rs)]
    return ILQProblem(x, u, ca.SX(0, 1), ca.DM(A) @ x + ca.DM(B) @ u, stage,
                      [0.5 * ca.bilin(ca.DM(Q), x, x) for Q in Qs], list(sizes), horizon, name=name)


def double_integrators(N):
    """N decoupled planar double integrators (x = (p, v) per player), each paying only for its own
    state and control: the OLNE and the FNE are the players' own LQR solutions."""
    a, b = np.array([[1.0, 0.1], [0.0, 1.0]]), np.array([[0.005], [0.1]])
    A, B = np.kron(np.eye(N), a), np.kron(np.eye(N), b)
    Qs, Rs = [], []
    for i in range(N):
        Q, R = np.zeros((2 * N, 2 * N)), np.zeros((N, N))
        Q[2 * i:2 * i + 2, 2 * i:2 * i + 2] = np.diag([1.0 + i, 0.5])
        R[i, i] = 0.3 + 0.1 * i
        Qs.append(Q), Rs.append(R)
    return lq_problem(A, B, Qs, Rs, [1] * N, name=f"decoupled_{N}")


@pytest.mark.parametrize("N", [1, 3])
def test_open_loop_equals_feedback_where_they_coincide(N):
    """One player (LQR), and players whose dynamics and costs are decoupled: the open-loop and
    the feedback solvers, LQ and iLQGames, give the same trajectory and gains (1e-10)."""
    pr = double_integrators(N)
    x0 = np.tile([1.0, -0.5], N) + 0.1 * np.arange(2 * N)
    T = pr.horizon
    X0, U0 = pr.rollout(x0, np.zeros((T, N)), np.zeros((T + 1, 2 * N)), np.zeros((T, N, 2 * N)),
                        np.zeros((T, N)), pr.zero_parameters())
    lq = pr.lq_approximation(X0, U0, pr.zero_parameters())
    ol, fb = lq_open_loop_nash(lq, pr.control_sizes), lq_feedback_nash(lq, pr.control_sizes)
    dx = x0 - X0[0]
    X_ol, X_fb = (equilibrium_trajectory(lq, g, dx)[0] for g in (ol, fb))
    assert relative(X_ol, X_fb) < 1e-10
    assert relative(ol.P, fb.P) < 1e-10 and relative(ol.alpha, fb.alpha) < 1e-10
    a, b = (solve_ilqgames(pr, x0, information=info) for info in ("open_loop", "feedback"))
    assert a.converged and b.converged and a.iterations == b.iterations == 2
    assert relative(a.X, b.X) < 1e-10 and relative(a.U, b.U) < 1e-10
    assert relative(a.policy.P, b.policy.P) < 1e-10


def test_open_loop_differs_from_feedback_in_a_coupled_game():
    """Two players sharing a double integrator, each pulling its position to its own target:
    the OLNE and the FNE trajectories differ by far more than tolerance, and each satisfies its
    own conditions only (the FNE is not a solution of the stacked open-loop conditions)."""
    A, B = np.array([[1.0, 0.1], [0.0, 1.0]]), np.array([[0.005, 0.005], [0.1, 0.1]])
    Qs = [np.diag([1.0, 0.1]), np.diag([3.0, 0.0])]
    pr = lq_problem(A, B, Qs, [np.diag([1.0, 0.2]), np.diag([0.1, 0.5])], [1, 1], horizon=20)
    x0 = np.array([2.0, 0.0])
    ol, fb = (solve_ilqgames(pr, x0, information=info) for info in ("open_loop", "feedback"))
    assert ol.converged and fb.converged
    assert relative(ol.X, fb.X) > 1e-2
    lq = pr.lq_approximation(np.zeros_like(ol.X), np.zeros_like(ol.U), pr.zero_parameters())
    Xr, Ur, _ = stacked_first_order_conditions(lq, [1, 1], x0)
    assert relative(ol.X, Xr) < 1e-10 and relative(fb.X, Xr) > 1e-2


def test_one_player_matches_its_problem_made_open_loop():
    """ILQProblem.open_loop_nash (fused, regularised) = lq_open_loop_nash of the regularised LQ
    approximation, on a nonlinear two-player problem with cross terms and parameters p_t."""
    pr = cross_term_problem()
    rng = np.random.default_rng(1)
    X, U, Pm = rng.normal(size=(26, 3)), rng.normal(size=(25, 3)), rng.normal(size=(25, 2))
    for eps in ((0.0, 0.0), (3.0, 2.0)):
        g = pr.open_loop_nash(X, U, Pm, *eps)
        lq = pr.lq_approximation(X, U, Pm)
        lq["Q"] = lq["Q"] + eps[0] * np.eye(3)
        lq["R"][:, 0, :2, :2] += eps[1] * np.eye(2)
        lq["R"][:, 1, 2:, 2:] += eps[1]
        ref = lq_open_loop_nash(lq, [2, 1])
        assert relative(g.P, ref.P) < 1e-12 and relative(g.alpha, ref.alpha) < 1e-12


def test_theta_columns_of_the_realisation_are_the_olne_theta_derivative():
    """In an LQ game over x̃ = (x, θ) the feedback realisation is the OLNE of every subgame, so
    the law solved at θ, evaluated at another θ', is the OLNE solved at θ' (its θ-columns −P_θ
    are exact; with P = 0 they would be zero). Whereas the FNE's law is not the OLNE's."""
    sc = toy_game(0.0, 1.0)
    pr = game_problem(sc)
    x = np.array([0.7, -0.4])
    laws = {}
    for theta in (1.0, 1.6):
        x0 = np.concatenate([sc.x0, [theta]])
        laws[theta] = solve_ilqgames(pr, x0, information="open_loop").policy
    for t in (0, 9, sc.horizon - 1):
        xt = np.concatenate([x, [1.6]])
        assert np.allclose(laws[1.0](t, xt), laws[1.6](t, xt), atol=1e-9, rtol=0)
    assert np.max(np.abs(laws[1.0].P[:, :, 2])) > 0.1
    fb = solve_ilqgames(pr, np.concatenate([sc.x0, [1.6]])).policy
    assert np.max(np.abs(fb(5, xt) - laws[1.6](5, xt))) > 1e-3


@pytest.fixture(scope="module")
def unicycle():
    mod, sc = scenario_module("unicycle_benchmark"), load_scenario("unicycle_benchmark")
    return mod, sc, mod.benchmark_problem(sc)


def test_nonlinear_olne_on_the_unicycle_game_passes_the_open_loop_check(unicycle):
    """The benchmark's settings converge; the tight fixed point is a local OLNE (no player
    gains by changing its own sequence, first-order residual small, every own-sequence
    Hessian positive definite); the loose stopping point, a perturbed OLNE and the FNE are not."""
    mod, sc, pr = unicycle
    loose = solve_ilqgames(pr, sc.x0, options=mod.benchmark_options(), information="open_loop")
    assert loose.converged and 5 <= loose.iterations <= 40
    tight = solve_ilqgames(pr, sc.x0, options=mod.benchmark_options(tolerance=1e-6,
                                                                    max_iterations=200),
                           information="open_loop")
    assert tight.converged
    alpha = pr.open_loop_nash(tight.X, tight.U, pr.zero_parameters(), 5.0, 5.0).alpha
    assert np.max(np.abs(alpha)) < 1e-5                   # a fixed point of the open-loop step
    check = verify_open_loop_equilibrium(pr, sc.x0, tight.X, tight.U)
    assert check.first_order_residual < 1e-3 and all(check.positive_definite)
    assert all(g.converged and abs(g.relative_gain) < 1e-6 for g in check.gains), check.gains
    U = tight.U + 0.05 * np.random.default_rng(0).standard_normal(tight.U.shape)
    X, U = pr.rollout(sc.x0, U, tight.X, np.zeros((pr.horizon, pr.m, pr.n)), np.zeros_like(U),
                      pr.zero_parameters())
    for what, (Xo, Uo) in (("loose", (loose.X, loose.U)), ("perturbed", (X, U))):
        gains = open_loop_unilateral_gains(pr, Xo, Uo, sc.x0)
        assert max(g.relative_gain for g in gains) > 1e-4, what
    fb = solve_ilqgames(pr, sc.x0, options=mod.benchmark_options(tolerance=1e-6,
                                                                 max_iterations=200))
    assert max(g.relative_gain for g in open_loop_unilateral_gains(pr, fb.X, fb.U, sc.x0)) > 1e-4
    # ... and the OLNE's feedback realisation is not a feedback Nash law
    assert max(g.relative_gain for g in verify_equilibrium(pr, tight.policy, sc.x0, tight.X,
                                                           tight.U).gains) > 1e-4


@needs_cc
def test_compiled_open_loop_solve_reproduces_default(unicycle):
    mod, sc, pr = unicycle
    a, b = (solve_ilqgames(dataclasses.replace(pr, jit=jit), sc.x0, options=mod.benchmark_options(),
                           information="open_loop") for jit in (False, True))
    assert a.iterations == b.iterations
    assert np.array_equal(a.X, b.X) and np.array_equal(a.policy.P, b.policy.P)


def condensed(lq, i, sizes):
    """Player i's cost in its own control sequence, the others fixed, condensed: the gradient
    and Hessian of Jᵢ(δUⁱ) at δU = 0 (δX = G δUⁱ)."""
    A, B, Q, l, R, r, S = (lq[k] for k in "A B Q l R r S".split())
    T, n, _ = B.shape
    off = np.cumsum([0] + list(sizes))
    own, mi = slice(off[i], off[i + 1]), sizes[i]
    G = np.zeros(((T + 1) * n, T * mi))
    for t in range(T):
        G[(t + 1) * n:(t + 2) * n] = A[t] @ G[t * n:(t + 1) * n]
        G[(t + 1) * n:(t + 2) * n, t * mi:(t + 1) * mi] += B[t][:, own]
    Qz = np.zeros(((T + 1) * n,) * 2)
    Ru, Su = np.zeros((T * mi,) * 2), np.zeros((T * mi, (T + 1) * n))
    for t in range(T + 1):
        Qz[t * n:(t + 1) * n, t * n:(t + 1) * n] = Q[t, i]
    for t in range(T):
        Ru[t * mi:(t + 1) * mi, t * mi:(t + 1) * mi] = R[t, i][own, own]
        Su[t * mi:(t + 1) * mi, t * n:(t + 1) * n] = S[t, i][own]
    H = G.T @ Qz @ G + Ru + Su @ G + G.T @ Su.T
    g = G.T @ l[:, i].ravel() + np.concatenate([r[t, i][own] for t in range(T)])
    return g, H


@pytest.mark.parametrize("convex", [True, False])
def test_open_loop_conditions_are_the_condensed_gradient_and_hessian(convex):
    """The check's gradients are the condensed gradients, and its pivots are those of the
    condensed Hessian (Π det = det, PD exactly when it is), also where a player's problem is
    not convex (a negative state weight)."""
    rng = np.random.default_rng(4)
    sizes = (1, 2)
    lq = random_lq_game(rng, 3, sizes, 8)
    if not convex:
        lq["Q"][:, 1] -= 4 * np.eye(3)
    grads, pivots = open_loop_conditions(lq, sizes)
    for i in range(len(sizes)):
        g, H = condensed(lq, i, sizes)
        assert relative(grads[i].ravel(), g) < 1e-12
        sign, logdet = np.linalg.slogdet(H)
        signs, logdets = np.linalg.slogdet(pivots[i])
        assert sign == np.prod(signs) and abs(logdet - logdets.sum()) < 1e-9 * abs(logdet)
        pd = bool(np.all(np.linalg.eigvalsh(pivots[i]).min(axis=1) > 0))
        assert pd == (np.linalg.eigvalsh(H).min() > 0)
    assert pd == convex


def test_a_singular_coupled_system_names_its_step():
    """At t = 5 player 2's control does not move the state and its own rows of R₂ repeat player
    1's: the players' reaction lines are parallel (no unique OLNE from there). And an
    open-loop-only breakdown: at t = 6 the coupled matrix with the costate maps Mᵢ is singular
    (player 2's rows of R₂ chosen so), where the feedback recursion solves its own."""
    rng = np.random.default_rng(0)
    lq = random_lq_game(rng, 4, (1, 1), 12)
    lq["B"][5] = 0.0
    lq["R"][5, 0] = [[1.0, 1.0], [1.0, 2.0]]
    lq["R"][5, 1] = [[3.0, 2.0], [2.0, 2.0]]
    with pytest.raises(SolverError, match=r"step t = 5 has condition number"):
        lq_open_loop_nash(lq, [1, 1])

    lq = random_lq_game(np.random.default_rng(1), 3, (1, 1), 12)
    t = 6
    tail = {k: v[t + 1:] for k, v in lq.items()}          # the subgame from t + 1: its M_{t+1}
    M = lq_open_loop_nash(tail, [1, 1]).Z[0]
    b = lq["B"][t]
    K1 = lq["R"][t, 0][0] + b[:, 0] @ M[0] @ b             # player 1's row of the coupled matrix
    row = 2.0 * K1 - b[:, 1] @ M[1] @ b
    lq["R"][t, 1][1, :] = lq["R"][t, 1][:, 1] = row
    bound = re.escape(f"{MAX_CONDITION:.0e}")
    with pytest.raises(SolverError, match=rf"at step t = {t} has condition number .* > {bound}"
                                          rf".*subgames from t = {t}"):
        lq_open_loop_nash(lq, [1, 1])
    fb = lq_feedback_nash(lq, [1, 1])
    assert np.all(np.isfinite(fb.P)) and np.max(np.abs(fb.P)) < 1e3


def test_bad_information_and_singular_games_raise_solver_errors():
    pr = double_integrators(2)
    with pytest.raises(SolverError, match=r"decoupled_2: information='closed' is not one of "
                                          r"feedback, open_loop"):
        solve_ilqgames(pr, np.ones(4), information="closed")
    singular = lq_problem(np.eye(2), np.zeros((2, 2)), [np.eye(2)] * 2,
                          [np.ones((2, 2)), 2 * np.ones((2, 2))], [1, 1], name="parallel")
    with pytest.raises(SolverError, match=r"parallel: the open-loop Nash recursion produced "
                                          r"non-finite gains at step t = 11"):
        solve_ilqgames(singular, np.ones(2), information="open_loop")

