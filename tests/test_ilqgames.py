"""iLQGames: exact in one iteration on LQ games, stopping reasons, warm starts, and where the
θ-gains −P_θ are the exact derivative ∂π/∂θ of the re-solved equilibrium (and where not)."""

import numpy as np
import pytest

from intentdemo import load_scenario
from intentdemo.games.equilibrium import game_problem, solve_game
from intentdemo.solvers.ilqgames import ILQGamesOptions, solve_ilqgames
from intentdemo.solvers.lq.riccati import lq_feedback_nash

from reference import best_response, toy_game


def augmented_x0(sc):
    return np.concatenate([sc.x0, sc.theta_true])


def test_one_iteration_from_any_start_is_the_exact_lq_fne():
    """Lunar lander (LQ): after one iteration from random controls the gains equal the foundation's
    LQ FNE to 1e-9, no feed-forward is left, and each player's law is its own best response
    (independent numpy dynamic programming)."""
    sc = load_scenario("lunar_lander")
    prob, x0 = game_problem(sc), augmented_x0(sc)
    U0 = np.random.default_rng(3).normal(size=(sc.horizon, prob.m))
    res = solve_ilqgames(prob, x0, init=U0, options=ILQGamesOptions(max_iterations=1))
    assert res.status == "iteration limit" and res.iterations == 1
    Pm = prob.zero_parameters()
    reference = solve_game(sc).result                     # from zero controls, to convergence
    lq = prob.lq_approximation(res.X, res.U, Pm)
    sol = lq_feedback_nash(lq, prob.control_sizes)
    np.testing.assert_allclose(res.policy.P, sol.P, atol=1e-9, rtol=0)
    np.testing.assert_allclose(res.policy.P, reference.policy.P, atol=1e-9, rtol=0)
    np.testing.assert_allclose(res.U, reference.U, atol=1e-9, rtol=0)
    assert np.max(np.abs(sol.alpha)) < 1e-9
    off = np.cumsum([0] + prob.control_sizes)
    for i in range(len(prob.control_sizes)):
        K, k = best_response(lq, prob.control_sizes, res.policy.P, np.zeros_like(res.U), i)
        np.testing.assert_allclose(K, res.policy.P[:, off[i]:off[i + 1]], atol=1e-9, rtol=0)
        assert np.max(np.abs(k)) < 1e-9


def test_stopping_reasons():
    sc = load_scenario("furniture")
    prob, x0 = game_problem(sc), augmented_x0(sc)
    done = solve_ilqgames(prob, x0)
    assert done.converged and done.status == "converged" and done.iterations < 40
    assert done.reason.startswith(f"converged at iteration {done.iterations}")
    assert done.history[-1]["change"] < 1e-6

    limited = solve_ilqgames(prob, x0, options=ILQGamesOptions(max_iterations=2))
    assert not limited.converged and limited.status == "iteration limit"
    assert "iteration limit 2 reached" in limited.reason

    stuck = solve_ilqgames(prob, x0, options=ILQGamesOptions(trust_region=1e-9,
                                                            max_backtracking=3))
    assert stuck.status == "line search failed" and "trust region" in stuck.reason
    zero = prob.rollout(x0, np.zeros((sc.horizon, prob.m)), np.zeros((sc.horizon + 1, prob.n)),
                        np.zeros((sc.horizon, prob.m, prob.n)), np.zeros((sc.horizon, prob.m)),
                        prob.zero_parameters())[0]
    np.testing.assert_array_equal(stuck.X, zero)          # the nominal is kept


def test_warm_start_from_the_equilibrium_converges_at_once():
    sc = load_scenario("platooning")
    prob, x0 = game_problem(sc), augmented_x0(sc)
    cold = solve_ilqgames(prob, x0)
    warm = solve_ilqgames(prob, x0, init=cold.U)
    assert cold.converged and cold.iterations > 5
    assert warm.converged and warm.iterations == 1
    np.testing.assert_allclose(warm.U, cold.U, atol=1e-5)
    np.testing.assert_allclose(warm.policy.P, cold.policy.P, atol=1e-4)


def test_a_cut_step_is_not_convergence():
    """With a tiny trust region every step is cut: small state changes must not count as
    convergence (the change is scaled back to a full step before the test)."""
    sc = load_scenario("furniture")
    res = solve_ilqgames(game_problem(sc), augmented_x0(sc), options=ILQGamesOptions(
        trust_region=1e-3, max_iterations=20, max_backtracking=40))
    assert all(h["change"] <= 1e-3 for h in res.history)
    assert not res.converged and res.status == "iteration limit"


def theta_gain_error(sc, h, options):
    """max_t |central FD of the re-solved policy at the nominal state − (−P_θ)|, and max |P_θ|."""
    n, theta = sc.n, sc.theta_true
    g0, gp, gm = (solve_game(sc, theta=th, options=options) for th in (theta, theta + h, theta - h))
    fd = np.array([(gp.policy(t, np.concatenate([g0.policy.x_ref[t][:n], theta + h]))
                    - gm.policy(t, np.concatenate([g0.policy.x_ref[t][:n], theta - h]))) / (2 * h)
                   for t in range(sc.horizon)])
    gain = -g0.policy.P[:, :, n:][..., 0]
    return fd, gain


TIGHT = ILQGamesOptions(tolerance=1e-12, max_iterations=300)


@pytest.mark.parametrize("quartic, coupled, exact", [(0.0, 1.0, True), (1.0, 0.0, True),
                                                     (1.0, 1.0, False)])
def test_theta_gains_against_finite_differences(quartic, coupled, exact):
    """LQ game, or non-quadratic costs with player 1 not depending on player 2: −P_θ is the
    derivative of the re-solved equilibrium (1e-7). Coupled non-quadratic costs: the others'
    gains in each player's first-order conditions change with the nominal, so −P_θ is only the
    local LQ game's θ-gain (here a few % off), as documented in intentdemo.game."""
    fd, gain = theta_gain_error(toy_game(quartic, coupled), 1e-4, TIGHT)
    err = np.max(np.abs(fd - gain)) / np.max(np.abs(gain))
    if exact:
        assert err < 1e-7
    else:
        assert 1e-4 < err < 0.1


def test_theta_gains_on_the_nonlinear_furniture_game():
    """Nonlinear dynamics: the finite differences converge in h (the equilibrium is smooth in θ),
    and −P_θ points the same way (sign at every step and cosine > 0.9 per control), but is not
    the exact derivative (documented in intentdemo.game; numbers in the report)."""
    sc = load_scenario("furniture")
    fd, gain = theta_gain_error(sc, 1e-4, TIGHT)
    fd_coarse, _ = theta_gain_error(sc, 1e-3, TIGHT)
    assert np.max(np.abs(fd - fd_coarse)) < 1e-5
    assert np.all(np.sign(fd) == np.sign(gain))
    cos = np.sum(fd * gain, axis=0) / (np.linalg.norm(fd, axis=0) * np.linalg.norm(gain, axis=0))
    assert np.all(cos > 0.9)
    assert np.max(np.abs(fd - gain)) / np.max(np.abs(gain)) > 1e-3   # not exact: see the docs
