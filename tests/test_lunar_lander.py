"""Algorithm 1 on the LQ lunar lander: Propositions 1 and 2, hypothesis H2, closed-loop consistency."""

import numpy as np
import pytest

from intentdemo.games.belief_system import BeliefSystem
from intentdemo.experiment.config import ExperimentConfig, ScheduleEntry, load_config
from intentdemo.experiment.pipeline import run_experiment
from intentdemo.games.equilibrium import solve_game
from intentdemo.model.scenario import load_scenario
from intentdemo.experiment.simulate import simulate
from intentdemo.solvers.ilqr import solve_ilqr

from conftest import REPO
from reference import LanderReference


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


def reference(res) -> LanderReference:
    return LanderReference(res.scenario.parameters, res.config.rho1, res.config.rho2)


def test_game_is_the_independent_feedback_nash_equilibrium():
    """The game's laws equal the coupled Riccati recursion written in plain numpy (tests/reference.py)."""
    res = run_experiment(ExperimentConfig(scenario="lunar_lander", models=["complete"]))
    ref, pol = reference(res), res.game.policy
    for i, rows in enumerate((slice(0, 1), slice(1, 3))):
        assert np.max(np.abs(pol.P[:, rows] - ref.P[i][:, :, :5])) < 1e-9          # gains in (x, θ)
        const = pol.u_ref[:, rows] + np.einsum("tij,tj->ti", pol.P[:, rows], pol.x_ref)
        assert np.max(np.abs(const + ref.P[i][:, :, 5])) < 1e-9                    # affine term


def test_demonstration_optimum_is_the_dense_qp_optimum():
    """H2's teaching problem (ρ2 = 4): iLQR's cost and plan equal one dense QP solved by numpy."""
    res = run_experiment(load_config(REPO / "configs" / "h2_lunar_lander.yaml"))
    ref = reference(res)
    U, J = ref.optimum(ref.z0())
    assert res.demonstration.cost == pytest.approx(J, rel=1e-10)
    assert np.max(np.abs(res.demonstration.U[:, 0] - U)) < 1e-7


def test_closed_loop_under_noise_plays_the_optimal_feedback_law():
    """With actuation noise on the autopilot (the state leaves the plan, so the feedback gains act)
    and θ* switching 25 → 50 at t = 20, every executed u¹_t equals the first control of the
    dense-QP optimum re-solved from the state reached (x_t, θ̂_t, θ*_t): π̄¹ is the optimal law
    everywhere (principle of optimality), with no recomputation. Every step also follows the
    physics and the gradient-MLE update of the reference model."""
    cfg = load_config(REPO / "configs" / "h2_lunar_lander.yaml")
    cfg.noise.sigma = {"autopilot": 0.5}
    res = run_experiment(cfg)
    ref, run = reference(res), res.runs["active"]
    plan = res.demonstration.U[:, 0]
    assert np.max(np.abs(run.u[:, 0] - plan)) > 1.0                 # far from the noise-free plan
    for t in range(ref.T):
        z = np.concatenate([run.x[t], run.means[t, 0], run.theta_true[t], [1.0]])
        U, _ = ref.optimum(z, t)
        assert abs(run.u[t, 0] - U[0]) < 1e-7 * max(1.0, abs(U[0])), t
        x_hat = np.concatenate([run.x[t], run.theta_true[t], [1.0]])
        x_next = ref.A @ x_hat + ref.B[0] @ run.u[t, :1] + ref.B[1] @ run.u[t, 1:]
        assert np.allclose(run.x[t + 1], x_next[:4], atol=1e-9), t
        K = ref.theta_gain(t)
        predicted = ref.law(0, t, run.x[t], run.means[t, 0])
        mle = run.means[t, 0] + 2 * ref.alpha * K.T @ (run.u[t, :1] - predicted)
        assert np.allclose(run.means[t + 1, 0], mle, atol=1e-9), t
    noise = run.u[:, 1:] - np.array([ref.law(1, t, run.x[t], run.means[t, 0]) for t in range(ref.T)])
    assert 0.4 < noise.std() < 0.6                                  # the autopilot played π² + noise


def test_teaching_law_is_the_re_solved_optimum_at_any_state():
    """Off the plan too: at random (t, x, θ̂, θ*) the teaching law π̄¹_t(z) of the ρ1 = 0 problem
    (Prop. 1) equals the first control of the dense QP re-solved from there."""
    res = run_experiment(load_config(REPO / "configs" / "prop1_lunar_lander.yaml"))
    ref, law = reference(res), res.demonstration.policy
    rng = np.random.default_rng(3)
    for t in (0, 7, 31, ref.T - 1):
        x = np.array(ref.p["x0"]) + rng.normal(scale=[5.0, 5.0, 2.0, 2.0])
        theta_hat, theta = rng.uniform(-10, 40), rng.uniform(10, 40)
        U, _ = ref.optimum(np.concatenate([x, [theta_hat, theta, 1.0]]), t)
        u = law(t, np.concatenate([x, [theta_hat, theta]]))
        assert abs(u[0] - U[0]) < 1e-7 * max(1.0, abs(U[0])), t


def test_proposition_1_contraction_and_optimality():
    """Prop. 1 (ρ1 = 0): with K_θ from the independent equilibrium and the paper's step
    α_paper = 2α ∈ (0, 1) (our α is half the paper's), c = max_t σ_max(1 − α_paper K_θ²) < 1; the
    proof's policy u¹ = π¹(x; θ*) (the passive model) contracts the error by exactly
    (1 − α_paper K_θ,t²) at every step; the optimal law (active) is the dense-QP optimum of
    ρ2 Σ_t (θ̂_t − θ*)², which is no larger than the proof policy's."""
    cfg = load_config(REPO / "configs" / "prop1_lunar_lander.yaml")
    assert cfg.rho1 == 0 and cfg.rho2 > 0
    res = run_experiment(cfg)
    ref = reference(res)
    alpha_paper = 2 * ref.alpha
    assert 0 < alpha_paper < 1
    factors = np.array([1 - alpha_paper * ref.theta_gain(t)[0, 0] ** 2 for t in range(ref.T)])
    assert np.max(np.abs(factors)) < 1                                # the condition, c < 1
    run = res.runs["passive"]
    e0 = run.means[0, 0, 0] - run.theta_true[0, 0]
    expected = e0 * np.concatenate([[1.0], np.cumprod(factors)])
    assert np.allclose(run.means[:, 0, 0] - run.theta_true[:, 0], expected, rtol=1e-9, atol=1e-9 * abs(e0))
    proof_cost = float(np.sum(expected ** 2))
    _, J = ref.optimum(ref.z0())
    cum = {m: res.metrics[m]["estimates"]["autopilot"]["cumulative_squared_error"] for m in res.runs}
    assert cum["passive"] == pytest.approx(proof_cost, rel=1e-9)
    assert cfg.rho2 * cum["active"] == pytest.approx(J, rel=1e-9)      # the optimum, ρ2 Σ err²
    assert J <= cfg.rho2 * proof_cost and cum["active"] < 0.5 * cum["passive"]


def test_proposition_2_active_beats_complete_information():
    """Prop. 2 (ρ1 = 1, ρ2 = 0, θ̂₀ = θ*): the complete-information controls Ũ are feasible in the
    demonstration problem at the complete-information cost; the cost's gradient there is nonzero
    (the Jacobian condition), so the optimum is strictly lower, by exactly ½∇ᵀH⁻¹∇ for this QP;
    the package's active cost is that optimum."""
    cfg = load_config(REPO / "configs" / "prop2_lunar_lander.yaml")
    assert cfg.rho1 == 1 and cfg.rho2 == 0
    res = run_experiment(cfg)
    assert np.array_equal(res.scenario.players[1].estimator.initial, res.scenario.theta_true)
    ref = reference(res)
    z0 = ref.z0()
    x, U_tilde = np.array(ref.p["x0"], float), []
    for t in range(ref.T):                                   # the complete-information game at θ*
        u = [ref.law(i, t, x, ref.p["theta"]) for i in range(2)]
        U_tilde.append(u[0][0])
        x = (ref.A @ np.concatenate([x, ref.p["theta"], [1.0]]) + ref.B[0] @ u[0] + ref.B[1] @ u[1])[:4]
    U_tilde = np.array(U_tilde)
    H, g, _, _, _ = ref.dense_qp(z0)
    J = {m: res.metrics[m]["total_cost"]["human"] for m in res.runs}
    assert ref.objective(z0, U_tilde) == pytest.approx(J["complete"], rel=1e-10)   # feasible
    grad = H @ U_tilde + g
    assert np.max(np.abs(grad)) > 1e-2                        # the Jacobian condition
    U_star, J_star = ref.optimum(z0)
    gap = 0.5 * grad @ np.linalg.solve(H, grad)
    assert J["complete"] - J_star == pytest.approx(gap, rel=1e-6)
    assert J["active"] == pytest.approx(J_star, rel=1e-10) and J["active"] < J["complete"] - 1.0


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
