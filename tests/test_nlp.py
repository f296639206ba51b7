"""The exact demonstration NLP: LQ exactness against an independent dense QP, warm starts, bounds
and path constraints, error messages, closed-loop use, and the iLQR-vs-NLP comparison."""

import json
import re

import casadi as ca
import numpy as np
import pytest
import yaml

from intentdemo import GradientMLE, ScenarioBuilder, SolverError
from intentdemo.games.belief_system import BeliefSystem
from intentdemo.cli import main
from intentdemo.studies.compare import comparison_dict, run_comparison
from intentdemo.experiment.config import ConfigError, load_config
from intentdemo.experiment.pipeline import run_experiment
from intentdemo.games.equilibrium import solve_game
from intentdemo.io.provenance import config_sha256
from intentdemo.experiment.simulate import simulate
from intentdemo.solvers.ilqr import solve_ilqr
from intentdemo.solvers.nlp import (DemonstrationNLP, NLPOptions, RecedingHorizon, feedback_policy,
                                   solve_nlp)

from conftest import REPO
from reference import dense_qp, lunar


def test_lq_nlp_equals_exact_lqr_and_costates_are_the_multipliers():
    sc, system, params, z0 = lunar()
    problem = system.problem
    lqr = solve_ilqr(problem, z0, params=params)        # exact LQR (one Riccati pass)
    X, U, J = dense_qp(problem, z0, params)             # independent dense solve
    assert abs(lqr.cost - J) / abs(J) < 1e-10
    nlp = DemonstrationNLP(problem, **system.nlp_constraints())
    res = solve_nlp(nlp, z0, params=params)
    assert res.converged and res.status == "Solve_Succeeded"
    assert abs(res.cost - lqr.cost) / abs(lqr.cost) < 1e-8
    assert abs(res.cost - J) / abs(J) < 1e-8
    assert np.max(np.abs(res.X - lqr.X)) < 1e-6 and np.max(np.abs(res.U - lqr.U)) < 1e-6
    assert np.max(np.abs(res.X - X)) < 1e-6 and np.max(np.abs(res.U - U)) < 1e-6
    assert res.max_constraint_violation < 1e-9
    # CasADi's λ_g (Lagrangian f + λᵀg) of F_t − z_{t+1} = 0 is ζ_{t+1}, of z_0 = z̄_0 is −ζ_0
    scale = np.max(np.abs(lqr.costates))
    assert np.max(np.abs(res.costates - lqr.costates)) < 1e-7 * scale
    # so the primal+dual warm start from the LQR is already optimal
    warm = solve_nlp(nlp, z0, params=params, init=nlp.start_from("warm_primal_dual", z0, params, lqr))
    assert warm.converged and warm.iterations <= 1


def test_bounds_enforced_exactly_and_resolve_from_own_solution_is_cheap():
    sc, system, params, z0 = lunar(bound=1.0)
    problem = system.problem
    lqr = solve_ilqr(problem, z0, params=params)        # unconstrained: it violates the bound
    assert np.max(np.abs(lqr.U)) > 1.5
    nlp = DemonstrationNLP(problem, **system.nlp_constraints())
    results = {s: solve_nlp(nlp, z0, params=params, init=nlp.start_from(s, z0, params, lqr)) for s in
               ("cold", "warm_primal", "warm_primal_dual")}
    X, U, J = dense_qp(problem, z0, params, bounds=(-1.0, 1.0))
    for r in results.values():
        assert r.converged and np.max(np.abs(r.U)) <= 1.0 + 1e-8
        assert abs(r.cost - J) / J < 1e-8 and np.max(np.abs(r.U - U)) < 1e-5
        assert r.cost > lqr.cost                   # the bound costs something
    viol, where = nlp.violation(lqr.X, lqr.U, z0, params)
    assert viol > 0.5 and "human_ax" in where
    for r in results.values():                          # re-solve from the NLP's own primal+dual
        again = solve_nlp(nlp, z0, params=params, init=nlp.resolve_guess(r))
        assert again.converged and again.iterations <= 2
        assert abs(again.cost - r.cost) <= 1e-9 * abs(r.cost)


def tiny(stage_extra=None, path=None, bounds=None):
    """A two-player double integrator with a point-estimate follower (for error messages)."""
    sc = ScenarioBuilder("tiny", dt=0.1, horizon=5)
    pos, vel = sc.state("position velocity")
    goal, = sc.intent("goal")
    u1, = sc.player("leader", "a")
    u2, = sc.player("follower", "a", estimator=GradientMLE(step=0.1, initial=[0.0]))
    sc.discrete_dynamics([pos + 0.1 * vel, vel + 0.1 * (u1 + u2)])
    extra = 0 if stage_extra is None else stage_extra(pos)
    sc.cost("leader", stage=(pos - goal) ** 2 + u1 ** 2 + extra, terminal=(pos - goal) ** 2)
    sc.cost("follower", stage=(pos - goal) ** 2 + u2 ** 2)
    if bounds is not None:
        sc.control_bounds("leader", *bounds)
    for name, expr, lo, hi in (path or []):
        sc.path_constraint(name, expr(pos, vel, u1), lo, hi)
    scenario = sc.build(x0=[0.0, 0.0], theta=[1.0])
    system = BeliefSystem(scenario, 1.0, 1.0)
    params = np.zeros((scenario.horizon, system.n_p))    # zero policies: valid data for the NLP
    return system, params, system.z0()


def solve_tiny(system, params, z0, **options):
    nlp = DemonstrationNLP(system.problem, options=NLPOptions(**options), **system.nlp_constraints())
    return solve_nlp(nlp, z0, params=params)


def test_nan_in_scenario_expressions_is_named_before_ipopt():
    system, params, z0 = tiny(stage_extra=lambda p: ca.sqrt(p - 1.0))   # √(−1) at p = 0
    with pytest.raises(SolverError, match=r"stage cost c̄_t is nan at step t = 0 of the cold"):
        solve_tiny(system, params, z0)
    system, params, z0 = tiny(stage_extra=lambda p: ca.sqrt(p))         # √0: derivative inf
    with pytest.raises(SolverError, match=r"derivative of the stage cost c̄_t with respect to "
                                          r"position is not finite at step t = 0"):
        solve_tiny(system, params, z0)
    sc = ScenarioBuilder("tiny_log", dt=0.1, horizon=3)
    p, = sc.state("position")
    sc.intent("goal")
    a, = sc.player("leader", "a")
    b, = sc.player("follower", "a", estimator=GradientMLE(step=0.1, initial=[0.0]))
    sc.discrete_dynamics([p + ca.log(p - 2.0) + a + b])
    sc.cost("leader", stage=p ** 2 + a ** 2)
    sc.cost("follower", stage=b ** 2)
    system = BeliefSystem(sc.build(x0=[0.0], theta=[0.0]), 1.0, 0.0)
    with pytest.raises(SolverError, match=r"dynamics F_t of 'position' is nan at step t = 0"):
        solve_tiny(system, np.zeros((3, system.n_p)), system.z0())


def test_infeasible_bounds_and_constraints_are_named():
    system, params, z0 = tiny(path=[("lift", lambda p, v, u: u, 2.0, 1.0)])
    with pytest.raises(SolverError, match="path constraint 'lift' has infeasible bounds"):
        solve_tiny(system, params, z0)
    with pytest.raises(SolverError, match="infeasible bounds on control 'leader_a'"):
        DemonstrationNLP(system.problem, **dict(system.nlp_constraints(),
                                                control_bounds=([1.0], [0.0])))
    system, params, z0 = tiny(path=[("floor", lambda p, v, u: p, 0.5, np.inf)])
    with pytest.raises(SolverError, match=r"'floor' does not depend on player 1's control and is "
                                          r"violated by the fixed initial state"):
        solve_tiny(system, params, z0)
    # each feasible alone, infeasible together: Ipopt's verdict, translated (a result, not raised)
    system, params, z0 = tiny(bounds=(-0.5, 0.5), path=[("push", lambda p, v, u: u, 1.0, np.inf)])
    res = solve_tiny(system, params, z0)
    assert not res.converged
    assert re.search(r"Infeasible_Problem_Detected.*path constraint 'push'", res.reason)


def test_non_converged_nlp_is_never_reported_as_good():
    system, params, z0 = tiny(stage_extra=lambda p: p ** 4)
    res = solve_tiny(system, params, z0, max_iterations=1)
    assert not res.converged and "Maximum_Iterations_Exceeded" in res.reason
    nlp = DemonstrationNLP(system.problem, **system.nlp_constraints())   # options per solve
    res = solve_nlp(nlp, z0, params=params, options=NLPOptions(max_iterations=1))
    assert not res.converged and res.status == "Maximum_Iterations_Exceeded"
    assert solve_nlp(nlp, z0, params=params).converged
    # in a comparison a failed start is recorded as failed and never picked as the NLP optimum
    cfg = load_config(REPO / "configs" / "h2_lunar_lander.yaml")
    cfg.solver.nlp.max_iterations = 0       # the cold start needs one iteration, the warm none
    cfg.compare.closed_loop = []
    comp = run_comparison(cfg)
    d = comparison_dict(comp)
    assert d["nlp"]["cold"]["success"] is False and d["nlp"]["cold"]["relative_gap_to_ilq"] is None
    assert d["best_start"] != "cold" and d["nlp"][d["best_start"]]["success"]
    cfg.compare.starts = ["cold"]
    with pytest.raises(SolverError, match="converged from no start"):
        run_comparison(cfg)


NONLINEAR = ["h4_furniture_theta_0.3.yaml", "h4_furniture_theta_1.1.yaml", "h3_platooning.yaml"]


@pytest.mark.parametrize("config", NONLINEAR)
def test_nonlinear_nlp_no_worse_than_ilqr_and_warm_start_helps(config):
    path = REPO / "configs" / config
    if not path.is_file():
        pytest.skip(f"{config} not in the repository")
    cfg = load_config(path)
    cfg.compare.closed_loop = ["tvlqr"]
    comp = run_comparison(cfg)
    d = comparison_dict(comp)
    J_ilq = d["ilq"]["objective"]
    for s in ("cold", "warm_primal", "warm_primal_dual"):
        r = d["nlp"][s]
        assert r["success"], r["message"]
        assert r["objective"] <= J_ilq + 1e-8 * abs(J_ilq), s       # an optimum, not a worse point
        assert r["max_constraint_violation"] < 1e-8
        # and it is a true local minimum of the NLP: the independent iLQR objective at the NLP's
        # trajectory agrees with Ipopt's
        res = comp.nlp[s]
        assert np.isclose(comp.system.problem.costs(res.X, res.U, comp.game.policy.flat())[0],
                          res.cost, rtol=1e-12)
    assert d["nlp"]["warm_primal_dual"]["iterations"] < d["nlp"]["cold"]["iterations"]
    assert d["nlp"]["warm_primal"]["iterations"] < d["nlp"]["cold"]["iterations"]
    nlp = DemonstrationNLP(comp.system.problem, **comp.system.nlp_constraints())
    z0, params = comp.system.z0(theta_star=comp.scenario.theta_true), comp.game.policy.flat()
    again = solve_nlp(nlp, z0, params=params, init=nlp.resolve_guess(comp.nlp["cold"]))
    assert again.converged and again.iterations <= 2
    # stationarity checked without Ipopt: central differences of the single-shooting cost
    # J(U) = Σ c̄_t + c̄_T along the rollout of U vanish at the NLP's controls
    pr, best = comp.system.problem, comp.nlp[comp.best]
    T, nz, m = pr.horizon, pr.n, pr.m

    def J(U):
        X, U = pr.rollout(z0, U, np.zeros((T + 1, nz)), np.zeros((T, m, nz)), np.zeros((T, m)), params)
        return pr.costs(X, U, params)[0]

    h, grad = 1e-5, np.zeros(T * m)
    for k in range(T * m):
        e = np.zeros(T * m)
        e[k] = h
        grad[k] = (J(best.U + e.reshape(T, m)) - J(best.U - e.reshape(T, m))) / (2 * h)
    assert np.max(np.abs(grad)) < 1e-7 * max(1.0, abs(best.cost))
    # TV-LQR about the NLP plan, no noise, constant θ*: the closed loop reproduces the plan
    run = comp.closed_loop["tvlqr"]
    best = comp.nlp[comp.best]
    assert np.max(np.abs(run.x - best.X[:, :comp.scenario.n])) < 1e-8


def test_multi_start_reports_the_best_objective_and_whether_ilqr_found_it():
    """compare.starts: the passive start is the rollout of the passive controls, the perturbed
    ones are seeded; comparison.json names the best objective over every converged start and
    says whether iLQR's optimum is it (a verdict that can be false)."""
    import dataclasses

    from intentdemo.studies.compare import best_found, initial_guesses
    from intentdemo.experiment.pipeline import demonstrate, prepare
    cfg = load_config(REPO / "configs" / "h4_furniture_theta_1.1.yaml")
    cfg.compare.closed_loop = []
    setup = prepare(cfg, "test")
    ilq = demonstrate(setup, cfg, "test")
    nlp = DemonstrationNLP(setup.system.problem, **setup.system.nlp_constraints())
    guesses = initial_guesses(nlp, setup, cfg, ilq)
    assert list(guesses) == ["cold", "warm_primal", "warm_primal_dual", "passive",
                             "perturbed_0", "perturbed_1", "perturbed_2"]
    passive = simulate("passive", setup.system, setup.game.policy, setup.schedule)
    assert np.allclose(guesses["passive"].U, passive.u[:, :2], atol=1e-12)
    assert np.allclose(guesses["passive"].Z[:, :3], passive.x, atol=1e-10)   # the same trajectory
    again = initial_guesses(nlp, setup, cfg, ilq)
    assert np.array_equal(again["perturbed_1"].U, guesses["perturbed_1"].U)            # seeded
    assert np.max(np.abs(guesses["perturbed_1"].U - guesses["perturbed_0"].U)) > 0.1
    comp = run_comparison(cfg)
    d = comparison_dict(comp)
    converged = {s: r["objective"] for s, r in d["nlp"].items() if r["success"]}
    assert len(converged) == d["starts_converged"] and d["starts"] == 7
    assert d["best_objective"] == min(converged.values()) == converged[d["best_start"]]
    assert d["ilq_is_best"] == (d["ilq"]["objective"] <= d["best_objective"] * (1 + 1e-8))
    worse = dataclasses.replace(comp, ilq=dataclasses.replace(comp.ilq, cost=comp.ilq.cost * 1.001))
    assert best_found(worse)["ilq_is_best"] is False


def test_receding_horizon_reproduces_the_plan_with_cheap_warm_resolves():
    cfg = load_config(REPO / "configs" / "h2_lunar_lander.yaml")
    sc, system, params, z0 = lunar(bound=1.0)     # the re-solves must keep the bound active
    nlp = DemonstrationNLP(system.problem, **system.nlp_constraints())
    plan = solve_nlp(nlp, z0, params=params)
    rh = RecedingHorizon(nlp, params, plan)
    game = solve_game(sc)
    schedule = np.tile(sc.theta_true, (sc.horizon + 1, 1))
    run = simulate("active", system, game.policy, schedule, teaching=rh)
    # Bellman: without disturbances every re-solve continues the same plan
    assert np.max(np.abs(run.x - plan.X[:, :sc.n])) < 1e-6
    assert np.max(np.abs(run.u[:, 0] - plan.U[:, 0])) < 1e-6
    assert len(rh.solve_time_s) == sc.horizon and max(rh.iterations) <= 2
    assert np.all(np.array(rh.solve_time_s) > 0) and np.all(run.action_time_s > 0)
    # the TV-LQR law about the plan ignores the bound; it is the LQR at the plan
    law = feedback_policy(system.problem, plan.X, plan.U, params)
    assert np.allclose(law(0, z0), plan.U[0])
    assert cfg.compare.closed_loop == ["tvlqr", "receding"]


def test_receding_horizon_under_noise_equals_the_exact_lqr_law():
    """LQ and unconstrained: the LQR law is optimal from every z, so re-solving the tail NLP from
    each disturbed z must reproduce it step by step (same noise sequence)."""
    sc, system, params, z0 = lunar()
    lqr = solve_ilqr(system.problem, z0, params=params)
    nlp = DemonstrationNLP(system.problem, **system.nlp_constraints())
    plan = solve_nlp(nlp, z0, params=params, init=nlp.start_from("warm_primal_dual", z0, params, lqr))
    game = solve_game(sc)
    schedule = np.tile(sc.theta_true, (sc.horizon + 1, 1))
    schedule[20:] = 40.0                       # an unforeseen change of θ* as well
    runs = [simulate("active", system, game.policy, schedule, teaching=law,
                     noise_sigma=np.array([0.3, 0.3]), rng=np.random.default_rng(7))
            for law in (lqr.policy, RecedingHorizon(nlp, params, plan))]
    assert np.max(np.abs(runs[0].x - plan.X[:, :sc.n])) > 1e-2   # the noise did act
    assert np.max(np.abs(runs[0].x - runs[1].x)) < 1e-6
    assert np.max(np.abs(runs[0].u - runs[1].u)) < 1e-6


BOUNDED = """
import numpy as np
from intentdemo.model.scenario import Bounds, scenario_module
base = scenario_module("lunar_lander")
PARAMETERS = dict(base.PARAMETERS)
def build(p):
    sc = base.build(p)
    sc.control_bounds["human"] = Bounds(np.array([-10.0]), np.array([10.0]))
    sc.path_constraints.append(("speed_limit", sc.x[2], -8.0, 8.0))
    return sc
"""


def test_comparison_says_what_only_the_nlp_enforces(tmp_path):
    (tmp_path / "bounded.py").write_text(BOUNDED)
    (tmp_path / "cfg.yaml").write_text("scenario: bounded.py\nrho1: 1.0\nrho2: 4.0\ntheta_schedule:\n"
                                       "  - {t: 0, theta: [25.0]}\n  - {t: 20, theta: [50.0]}\n")
    cfg = load_config(tmp_path / "cfg.yaml")
    cfg.compare.starts = ["cold", "warm_primal_dual"]
    comp = run_comparison(cfg)
    d = comparison_dict(comp)
    assert d["constraints"]["control_bounds"] and d["constraints"]["path_constraints"] == ["speed_limit"]
    assert d["constraints"]["ilq_max_violation"] > 1.0          # iLQR cannot enforce them
    best = comp.nlp[comp.best]
    assert np.max(np.abs(best.U)) <= 10 + 1e-7 and np.max(np.abs(best.X[:, 2])) <= 8 + 1e-7
    assert d["nlp"]["cold"]["objective"] > d["ilq"]["objective"]  # constrained optimum costs more
    assert abs(d["nlp"]["cold"]["objective"] - d["nlp"]["warm_primal_dual"]["objective"]) \
        < 1e-8 * d["ilq"]["objective"]                             # convex: one optimum
    cl = d["closed_loop"]
    assert cl["receding"]["max_constraint_violation"] < 1e-7      # re-solves keep the bounds
    assert cl["tvlqr"]["max_constraint_violation"] > 1.0          # the LQR feedback does not
    assert cl["ilq"]["max_constraint_violation"] > 1.0


def test_cli_compare_writes_json_and_plot(tmp_path, capsys):
    cfg = tmp_path / "cmp.yaml"
    cfg.write_text("scenario: lunar_lander\nrho1: 1.0\nrho2: 4.0\n"
                   "compare:\n  starts: [cold, warm_primal_dual]\n  closed_loop: [tvlqr]\n"
                   "solver:\n  nlp: {tolerance: 1.0e-10}\n")
    assert main(["compare", str(cfg), "--out", str(tmp_path / "out")]) == 0
    d = json.loads((tmp_path / "out" / "comparison.json").read_text())
    assert set(d["ilq"]) >= {"objective", "iterations", "time_s"}
    assert set(d["nlp"]) == {"cold", "warm_primal_dual"}
    for r in d["nlp"].values():
        assert set(r) >= {"objective", "iterations", "time_s", "status", "max_constraint_violation"}
    assert abs(d["relative_gap"]) < 1e-8 and d["max_trajectory_difference"] < 1e-6
    assert (tmp_path / "out" / "comparison.png").stat().st_size > 10_000
    written = yaml.safe_load((tmp_path / "out" / "config.yaml").read_text())   # the resolved config
    assert d["provenance"]["config_sha256"] == config_sha256(written)
    out = capsys.readouterr().out
    assert "NLP warm_primal_dual" in out and "relative gap" in out
    bad = tmp_path / "bad.yaml"
    bad.write_text("scenario: lunar_lander\ncompare:\n  starts: [lukewarm]\n")
    with pytest.raises(ConfigError, match=r"compare.starts.*'lukewarm'"):
        load_config(bad)
    assert main(["compare", str(bad)]) == 2


@pytest.mark.parametrize("method", ["nlp", "nlp_receding"])
def test_run_with_the_nlp_teaching_law_equals_the_exact_lqr_on_an_lq_game(method):
    """intentdemo run with solver.demonstration_method: nlp / nlp_receding executes the NLP's plan
    (TV-LQR about it, or re-solved each step); on the LQ lander both equal the exact LQR law,
    also under noise and the θ* switch."""
    cfg = load_config(REPO / "configs" / "h2_lunar_lander.yaml")
    cfg.models, cfg.noise.sigma = ["active"], {"human": 0.3, "autopilot": 0.3}
    exact = run_experiment(cfg).runs["active"]
    cfg.solver.demonstration_method = method
    cfg.solver.nlp.tolerance = 1e-12
    res = run_experiment(cfg)
    assert res.timing["demonstration_method"] == method
    assert np.max(np.abs(res.runs["active"].x - exact.x)) < 1e-6
    assert np.max(np.abs(res.runs["active"].u - exact.u)) < 1e-6


def test_unknown_demonstration_method_is_a_config_error(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("scenario: lunar_lander\nsolver: {demonstration_method: dp}\n")
    with pytest.raises(ConfigError, match="solver.demonstration_method': unknown method 'dp'"):
        load_config(path)


def test_the_layout_places_every_variable_and_row():
    """The one Layout against the NLP's own constraint function: the dynamics rows are
    F(z_t, u_t) − z_{t+1}, the path rows h(z_t, u_t), and every index maps back to its place."""
    system, params, z0 = tiny(path=[("lift", lambda p, v, u: u + v, -5.0, 5.0)])
    nlp = DemonstrationNLP(system.problem, **system.nlp_constraints())
    lay, rng = nlp.layout, np.random.default_rng(0)
    Z, U = rng.normal(size=(lay.H + 1, lay.nz)), rng.normal(size=(lay.H, lay.m))
    w = lay.pack(Z, U)
    assert w.size == lay.n_w and all(np.array_equal(a, b) for a, b in zip(lay.unpack(w), (Z, U)))
    g = np.asarray(nlp._eval(w, nlp.parameters(z0, params))[1]).ravel()
    assert g.size == lay.n_g
    initial, dynamics, path = lay.split_rows(g)
    F = np.array([np.asarray(system.problem.dynamics(Z[t], U[t], params[t])).ravel()
                  for t in range(lay.H)])
    assert np.allclose(initial, Z[0] - z0) and np.allclose(dynamics, F - Z[1:])
    assert np.allclose(path[:, 0], U[:, 0] + Z[:-1, 1])
    assert np.array_equal(lay.join_rows(initial, dynamics, path), g)
    assert lay.row(lay.rows_before(2)) == ("dynamics", 2, 0)
    assert lay.row(lay.rows_before(3) - 1) == ("path", 2, 0)
    assert lay.variable(lay.fixed_before(2)) == ("u", 2, 0)
    assert lay.variable(lay.fixed_before(2) - 1) == ("z", 2, lay.nz - 1)
