"""The coupled Riccati recursion gives a feedback Nash equilibrium: every player's gains are its own
best response (an independent time-varying LQR, written here in plain numpy) to the others' fixed
feedback policies."""

import numpy as np
import pytest

from intentdemo import load_scenario
from intentdemo.games.equilibrium import game_problem, solve_game
from intentdemo.solvers.lq.riccati import lq_feedback_nash

from reference import best_response


def random_lq_game(rng, n, sizes, T):
    m, N = sum(sizes), len(sizes)

    def spd(k, scale=1.0):
        a = rng.normal(size=(k, k))
        return scale * (a @ a.T / k + 0.5 * np.eye(k))

    A = np.array([np.eye(n) + 0.1 * rng.normal(size=(n, n)) for _ in range(T)])
    B = 0.3 * rng.normal(size=(T, n, m))
    Q = np.array([[spd(n) for _ in range(N)] for _ in range(T + 1)])
    l = rng.normal(size=(T + 1, N, n))
    R = np.zeros((T, N, m, m))
    off = np.cumsum([0] + list(sizes))
    for t in range(T):
        for i in range(N):
            R[t, i] = 0.2 * spd(m)                  # players care about everyone's controls
            R[t, i][off[i]:off[i + 1], off[i]:off[i + 1]] += spd(sizes[i])
    r = rng.normal(size=(T, N, m))
    S = 0.05 * rng.normal(size=(T, N, m, n))
    return dict(A=A, B=B, Q=Q, l=l, R=R, r=r, S=S)


@pytest.mark.parametrize("sizes", [(1, 2), (2, 1, 2)])
def test_random_lq_game_is_feedback_nash(sizes):
    rng = np.random.default_rng(len(sizes))
    lq = random_lq_game(rng, n=4, sizes=sizes, T=15)
    sol = lq_feedback_nash(lq, list(sizes))
    off = np.cumsum([0] + list(sizes))
    for i in range(len(sizes)):
        K, k = best_response(lq, sizes, sol.P, sol.alpha, i)
        assert np.max(np.abs(K - sol.P[:, off[i]:off[i + 1]])) < 1e-8
        assert np.max(np.abs(k - sol.alpha[:, off[i]:off[i + 1]])) < 1e-8


def test_perturbed_gains_are_not_nash():
    """The check can fail: perturb one player's gains and the others' best responses move."""
    rng = np.random.default_rng(7)
    lq = random_lq_game(rng, n=3, sizes=(1, 1), T=10)
    sol = lq_feedback_nash(lq, [1, 1])
    P = sol.P.copy()
    P[:, 0] += 0.1
    K, _ = best_response(lq, (1, 1), P, sol.alpha, 1)
    assert np.max(np.abs(K - sol.P[:, 1:2])) > 1e-4


def test_lunar_lander_policies_are_best_responses():
    sc = load_scenario("lunar_lander")
    game = solve_game(sc)
    assert game.result.converged and game.result.iterations == 2
    lq = game_problem(sc).lq_approximation(game.result.X, game.result.U, np.zeros((sc.horizon, 0)))
    alpha = np.zeros((sc.horizon, sum(sc.control_sizes)))      # about the equilibrium nominal
    for i in range(len(sc.players)):
        K, k = best_response(lq, sc.control_sizes, game.policy.P, alpha, i)
        assert np.max(np.abs(K - game.player_policy(sc, i).P)) < 1e-8
        assert np.max(np.abs(k)) < 1e-8


def test_theta_gain_is_exact_for_lq_games():
    """π(x; θ) is affine in θ for an LQ game: re-solving at θ + h moves u by −P_θ h exactly."""
    sc = load_scenario("lunar_lander")
    g0, g1 = solve_game(sc, theta=[25.0]), solve_game(sc, theta=[31.0])
    x = np.array([3.0, 20.0, 1.0, -2.0])
    for t in (0, 17, sc.horizon - 1):
        u0 = g0.policy(t, np.concatenate([x, [31.0]]))   # law solved at θ = 25, evaluated at 31
        u1 = g1.policy(t, np.concatenate([x, [31.0]]))
        assert np.allclose(u0, u1, atol=1e-9)


def test_unilateral_gains_vanish_at_equilibrium_and_not_elsewhere():
    from intentdemo.solvers.policy import AffinePolicy
    from intentdemo.solvers.nash_check import unilateral_gains
    sc = load_scenario("lunar_lander")
    game, problem = solve_game(sc), game_problem(sc)
    x0 = np.concatenate([sc.x0, sc.theta_true])
    assert all(abs(g.relative_gain) < 1e-9 and g.converged for g in unilateral_gains(problem, game.policy, x0))
    pol = game.policy
    detuned = AffinePolicy(pol.x_ref, pol.u_ref, pol.P * 0.7)        # not an equilibrium any more
    gains = unilateral_gains(problem, detuned, x0)
    assert max(g.relative_gain for g in gains) > 1e-5     # far above the 1e-9 tolerance
