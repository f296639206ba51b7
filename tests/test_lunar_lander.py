"""Algorithm 1 on the LQ lunar lander: Propositions 1 and 2, hypothesis H2, closed-loop consistency."""

import numpy as np
import pytest

from intentdemo.belief_system import BeliefSystem
from intentdemo.config import ExperimentConfig, ScheduleEntry, load_config
from intentdemo.experiment import run_experiment
from intentdemo.game import solve_game
from intentdemo.scenario import load_scenario
from intentdemo.simulate import simulate
from intentdemo.solvers.ilqr import solve_ilqr

from conftest import REPO


def test_lq_demonstration_is_exact_lqr_and_closed_loop_reproduces_it():
    sc = load_scenario("lunar_lander")
    game = solve_game(sc)
    system = BeliefSystem(sc, 1.0, 4.0)
    demo = solve_ilqr(system.problem, system.z0(), params=game.policy.flat())
    assert demo.converged and demo.iterations <= 2      # exact after one LQR pass
    # the law is exact for every z: it is the LQR of a linear-quadratic problem, so a second
    # LQ approximation at any other nominal gives the same gains
    lq = system.problem.lq_approximation(demo.X + 3.0, demo.U - 1.0, game.policy.flat())
    assert np.allclose(lq["A"], system.problem.lq_approximation(demo.X, demo.U, game.policy.flat())["A"])
    run = simulate("active", system, game.policy, np.tile(sc.theta_true, (sc.horizon + 1, 1)),
                   teaching=demo.policy)
    assert np.allclose(run.x, demo.X[:, :sc.n], atol=1e-9)
    assert np.allclose(run.u[:, :1], demo.U, atol=1e-9)
    c_demo = 4.0 * np.sum((run.means[:, 0, 0] - sc.theta_true[0]) ** 2)
    assert np.isclose(run.total_cost[0] + c_demo, demo.cost, rtol=1e-10)


def test_proposition_1_contraction_and_optimality():
    """With the proof's policy u¹ = π¹(x; θ*) the error contracts by σ_max(I − 2αK_θᵀK_θ) < 1 per
    step (our α is half the paper's), and the ρ1 = 0 optimum has no larger cumulative error."""
    cfg = load_config(REPO / "configs" / "prop1_lunar_lander.yaml")
    assert cfg.rho1 == 0 and cfg.rho2 > 0
    res = run_experiment(cfg)
    sc = res.scenario
    alpha = sc.players[1].estimator.step
    K = res.game.theta_gain(sc, 0)                                  # (T, m1, d)
    bounds = np.array([np.linalg.norm(np.eye(sc.d) - 2 * alpha * k.T @ k, 2) for k in K])
    assert bounds.max() < 1
    err = np.linalg.norm(res.runs["passive"].means[:, 0] - res.runs["passive"].theta_true, axis=1)
    ratios = err[1:] / err[:-1]
    resolved = err[:-1] > 1e-6 * err[0]             # below that, the ratio is round-off
    assert resolved.sum() > 30
    assert np.all(ratios[resolved] <= bounds[resolved] + 1e-7)
    cum = {m: res.metrics[m]["estimates"]["autopilot"]["cumulative_squared_error"] for m in res.runs}
    assert cum["active"] <= cum["passive"] + 1e-9
    assert cum["active"] < 0.5 * cum["passive"]       # and here far smaller


def test_proposition_2_active_beats_complete_information():
    cfg = load_config(REPO / "configs" / "prop2_lunar_lander.yaml")
    assert cfg.rho1 == 1 and cfg.rho2 == 0
    res = run_experiment(cfg)
    assert np.array_equal(res.scenario.players[1].estimator.initial, res.scenario.theta_true)
    J = {m: res.metrics[m]["total_cost"]["human"] for m in res.runs}
    # the Jacobian condition: d(task cost)/d(u¹) at the complete-information controls ≠ 0
    system = BeliefSystem(res.scenario, 1.0, 0.0)
    p, z0 = res.game.policy.flat(), system.z0()
    U = res.runs["complete"].u[:, :1].copy()
    prob = system.problem
    zeros = (np.zeros((prob.horizon, 1, prob.n)), np.zeros((prob.horizon, 1)))

    def cost(U):
        X, Uo = prob.rollout(z0, U, np.zeros((prob.horizon + 1, prob.n)), *zeros, p)
        return prob.costs(X, Uo, p)[0]

    assert np.isclose(cost(U), J["complete"], rtol=1e-10)
    h = 1e-4
    grad = [(cost(U + h * e.reshape(U.shape)) - cost(U - h * e.reshape(U.shape))) / (2 * h)
            for e in np.eye(U.size)[:10]]
    assert np.max(np.abs(grad)) > 1e-3
    assert J["active"] < J["complete"] - 1e-6


def test_h2_active_reaches_theta_faster_before_and_after_the_switch():
    cfg = load_config(REPO / "configs" / "h2_lunar_lander.yaml")
    assert [e.t for e in cfg.theta_schedule] == [0, 20]
    res = run_experiment(cfg)
    steps = {m: res.metrics[m]["estimates"]["autopilot"]["steps_to_reach"] for m in ("active", "passive")}
    assert len(steps["active"]) == 2
    for k in range(2):
        assert steps["active"][k] is not None and steps["passive"][k] is not None
        assert steps["active"][k] < steps["passive"][k]


def test_schedule_changes_theta_without_recomputing_the_policy():
    cfg = ExperimentConfig(scenario="lunar_lander", rho1=1.0, rho2=4.0, models=["active"],
                           theta_schedule=[ScheduleEntry(0, [25.0]), ScheduleEntry(20, [50.0])])
    res = run_experiment(cfg)
    assert res.timing["demonstration_iterations"] <= 2
    assert abs(res.runs["active"].x[-1, 0] - 50.0) < 1.0     # lands near the new target


@pytest.mark.parametrize("sigma", [0.5])
def test_actuation_noise_is_seeded(sigma):
    cfg = ExperimentConfig(scenario="lunar_lander", models=["passive"])
    cfg.noise.sigma = {"human": sigma}
    a, b = run_experiment(cfg), run_experiment(cfg)
    assert np.array_equal(a.runs["passive"].u, b.runs["passive"].u)
    cfg.noise.seed = 1
    c = run_experiment(cfg)
    assert not np.allclose(a.runs["passive"].u, c.runs["passive"].u)
