"""Player 1's iLQR demonstration problem over z = (x, (μʲ, Σʲ), θ*) with Gaussian beliefs, on the
nonlinear furniture and platooning games: the closed loop executes the iLQR law, the solution is
a local minimum, the belief update is the Kalman rule, and Σ_t does not depend on actions."""

import dataclasses
from functools import lru_cache

import numpy as np
import pytest

from intentdemo.games.belief_system import BeliefSystem
from intentdemo.experiment.config import load_config
from intentdemo.experiment.pipeline import run_experiment

from conftest import REPO

CONFIGS = {"furniture": "h4_furniture_theta_1.1.yaml", "platooning": "h3_platooning.yaml"}


@lru_cache(maxsize=None)
def result(name: str, rho2: float = 0.0):
    cfg = load_config(REPO / "configs" / CONFIGS[name])
    return run_experiment(dataclasses.replace(cfg, rho2=rho2, plots=False))


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_variance_is_the_same_under_active_and_passive(name):
    runs = result(name).runs
    assert runs["active"].covs is not None
    np.testing.assert_allclose(runs["active"].covs, runs["passive"].covs, rtol=0, atol=1e-12)
    assert np.all(np.diff(runs["active"].covs[:, :, 0, 0], axis=0) <= 0)  # it never grows
    assert np.max(np.abs(runs["active"].means - runs["passive"].means)) > 1e-3  # μ_t does differ


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_closed_loop_executes_the_ilqr_law(name):
    """Noise-free, the active run from z₀ reproduces the iLQR nominal, and player 1's task cost
    (ρ1 = 1, ρ2 = 0) is the iLQR's optimal cost."""
    res = result(name)
    demo, run = res.demonstration, res.runs["active"]
    assert demo.converged and demo.reason.startswith("converged at iteration")
    n = res.scenario.n
    np.testing.assert_allclose(run.x, demo.X[:, :n], rtol=0, atol=1e-9)
    np.testing.assert_allclose(run.u[:, :res.scenario.control_sizes[0]], demo.U, rtol=0, atol=1e-9)
    assert run.total_cost[0] == pytest.approx(demo.cost, rel=1e-9)


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_ilqr_solution_is_a_local_minimum(name):
    """Open-loop cost J(U) of the demonstration problem: zero directional derivatives (central
    differences) and no decrease along random directions."""
    res = result(name)
    demo, problem = res.demonstration, BeliefSystem(res.scenario, 1.0, 0.0).problem
    data, z0 = res.game.policy.flat(), demo.X[0]
    T, m, n = problem.horizon, problem.m, problem.n

    def J(U):
        X, U = problem.rollout(z0, U, np.zeros((T + 1, n)), np.zeros((T, m, n)), np.zeros((T, m)),
                               data)
        return float(problem.costs(X, U, data)[0])

    J0 = J(demo.U)
    assert J0 == pytest.approx(demo.cost, rel=1e-12)
    rng = np.random.default_rng(0)
    for _ in range(4):
        d = rng.normal(size=demo.U.shape)
        d /= np.linalg.norm(d)
        h = 1e-4
        slope = (J(demo.U + h * d) - J(demo.U - h * d)) / (2 * h)
        assert abs(slope) < 1e-5 * max(1.0, J0)
        assert J(demo.U + 0.05 * d) > J0 and J(demo.U - 0.05 * d) > J0


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_beliefs_follow_the_kalman_update(name):
    """Recompute every uncertain player's (μ, Σ) along the passive run in numpy:
    G = −P¹_t[:, θ], μ⁺ = μ + ΣGᵀ(I + GΣGᵀ)⁻¹(u¹ − π¹(x; μ)), Σ⁺ = Σ − ΣGᵀ(I + GΣGᵀ)⁻¹GΣ."""
    res = result(name)
    sc, run, game = res.scenario, res.runs["passive"], res.game
    law1 = game.player_policy(sc, 0)
    G = game.theta_gain(sc, 0)
    m1 = sc.control_sizes[0]
    for k, j in enumerate(j for j, p in enumerate(sc.players) if p.uncertain):
        est = sc.players[j].estimator
        mu, cov = est.mean0.copy(), est.cov0.copy()
        for t in range(sc.horizon):
            np.testing.assert_allclose(run.means[t, k], mu, atol=1e-10)
            np.testing.assert_allclose(run.covs[t, k], cov, atol=1e-10)
            S = np.eye(m1) + G[t] @ cov @ G[t].T
            K = cov @ G[t].T @ np.linalg.inv(S)
            innovation = run.u[t, :m1] - law1(t, np.concatenate([run.x[t], mu]))
            mu, cov = mu + K @ innovation, cov - K @ G[t] @ cov


def test_demonstration_weight_speeds_up_learning():
    """ρ2 > 0 adds Σⱼ‖μʲ − θ*‖² to player 1's cost: the active belief error drops, its task
    cost rises (the trade-off of paper H4's discussion)."""
    base, teach = result("furniture"), result("furniture", rho2=20.0)
    err = lambda r: np.sum((r.runs["active"].means[:, 0, 0] - r.runs["active"].theta_true[:, 0]) ** 2)  # noqa: E731
    assert err(teach) < err(base)
    assert teach.runs["active"].total_cost[0] > base.runs["active"].total_cost[0]
