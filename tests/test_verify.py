"""Self-verification (intentdemo.verify): every diagnostic code triggered by a small case and
absent from a good one; box-constrained iLQR against an independent bounded QP and the NLP;
the second-order Nash quantities against finite differences; exit codes and sweep columns."""

import json

import numpy as np
import pytest

from intentdemo.cli import main
from intentdemo.experiment.config import ExperimentConfig, from_dict, load_config
from intentdemo.experiment.pipeline import run_experiment
from intentdemo.games.equilibrium import game_problem, solve_game
from intentdemo.io.results import load_results
from intentdemo.model.scenario import load_scenario
from intentdemo.experiment.simulate import Labels, Run
from intentdemo.solvers.box_ilqr import box_qp, solve_box_ilqr
from intentdemo.solvers.nash_check import policy_evaluation
from intentdemo.solvers.nlp import DemonstrationNLP, NLPOptions, solve_nlp
from intentdemo.io.sweep_table import read_table
from intentdemo.studies.sweep import EXIT_INVALID_POINTS, plan, run_sweep
from intentdemo.experiment.verify import Diagnostic, divergence, valid

from conftest import REPO
from reference import dense_qp, lunar

BOUNDED = """
import numpy as np
from intentdemo.model.scenario import Bounds, scenario_module
base = scenario_module("lunar_lander")
PARAMETERS = dict(base.PARAMETERS, speed_limit=0.0)
def build(p):
    sc = base.build({k: v for k, v in p.items() if k != "speed_limit"})
    sc.control_bounds["human"] = Bounds(np.array([-2.0]), np.array([2.0]))
    if p["speed_limit"] > 0:
        sc.path_constraints.append(("speed_limit", sc.x[2], -p["speed_limit"], p["speed_limit"]))
    return sc
"""

CERTAIN = """
from intentdemo import ScenarioBuilder
PARAMETERS = {"horizon": 30}
def build(p):
    sc = ScenarioBuilder("certain", dt=0.2, horizon=p["horizon"])
    px, vx = sc.state("px vx")
    goal, = sc.intent("goal")
    a, = sc.player("leader", "a")
    b, = sc.player("follower", "a")
    sc.continuous_dynamics([vx, a + b])
    sc.cost("leader", stage=(px - goal) ** 2 + a ** 2, terminal=10 * (px - goal) ** 2)
    sc.cost("follower", stage=(px - goal) ** 2 + 2 * b ** 2 + vx ** 2)
    return sc.build(x0=[0.0, 0.0], theta=[3.0])
"""


def codes(diagnostics, level=None):
    return {d.code for d in diagnostics if level is None or d.level == level}


def write(tmp_path, name, text):
    (tmp_path / name).write_text(text)
    return tmp_path / name


def shipped_configs():
    """Every shipped config; a sweep config by its first and last points."""
    out = []
    for path in sorted((REPO / "configs").glob("*.yaml")):
        cfg = load_config(path)
        if cfg.sweep.active:
            points = plan(cfg, str(path))
            out += [(f"{path.name}[{p.index}]", from_dict(ExperimentConfig, p.config, p.where))
                    for p in (points[0], points[-1])]
        else:
            out.append((path.name, cfg))
    return out


@pytest.mark.parametrize("name,cfg", shipped_configs(), ids=lambda v: v if isinstance(v, str) else "")
def test_every_shipped_config_is_valid_without_warnings(name, cfg):
    res = run_experiment(cfg, name)
    assert res.valid and not [d for d in res.diagnostics if d.level != "info"], res.diagnostics
    assert "local_nash" in codes(res.diagnostics, "info")
    assert "estimator_contraction" in codes(res.diagnostics, "info")


def test_negative_effort_weight_is_invalid_and_names_the_parameter(tmp_path, capsys):
    cfg = write(tmp_path, "neg.yaml", "scenario: lunar_lander\nparameters: {human_effort_weight: -1.0}\n"
                "rho1: 1.0\nrho2: 4.0\nplots: false\n")
    assert main(["run", str(cfg), "--out", str(tmp_path / "out")]) == 1
    out = capsys.readouterr().out
    assert out.startswith("INVALID RESULT") and out.index("nonconvex_cost") < out.index("model ")
    d = json.loads((tmp_path / "out" / "results.json").read_text())
    assert d["valid"] is False and load_results(tmp_path / "out").valid is False
    diags = [Diagnostic(**x) for x in d["diagnostics"]]
    convex = [x for x in diags if x.code == "nonconvex_cost"]
    assert len(convex) == 1 and convex[0].level == "error" and convex[0].player == "human"
    assert "'human_effort_weight' = -1 (negative)" in convex[0].message and convex[0].value == -2
    nash = [x for x in diags if x.code == "not_local_nash"]
    assert {x.player for x in nash} == {"human"} and all(x.level == "error" for x in nash)
    curvature = next(x for x in nash if x.t is not None)
    assert curvature.value < 0                         # own-control Hessian eigenvalue
    gain = next(x for x in nash if x.t is None)
    assert gain.value > 1.0                            # the human gains by deviating
    assert "check_not_converged" in codes(diags, "warning")  # its cost is unbounded below
    # the shipped weight: convex, a local Nash equilibrium, nothing to warn about
    cfg.write_text("scenario: lunar_lander\nrho1: 1.0\nrho2: 4.0\nplots: false\n")
    assert main(["run", str(cfg), "--out", str(tmp_path / "ok"), "--strict"]) == 0
    assert "verification: valid, no warnings" in capsys.readouterr().out


def test_own_control_gradient_and_hessian_match_finite_differences():
    """policy_evaluation's Rᵢᵢ + BᵢᵀZᵢBᵢ and gradient at the lander's equilibrium = central
    differences of player i's cost when only its step-t control is perturbed and everybody
    (itself included) follows the feedback laws afterwards."""
    sc = load_scenario("lunar_lander")
    problem = game_problem(sc)
    game = solve_game(sc, problem=problem)
    X, U, pol = game.result.X, game.result.U, game.policy
    grads, H = policy_evaluation(problem.lq_approximation(X, U, problem.zero_parameters()),
                                 pol.P, problem.control_sizes)
    zero = problem.zero_parameters()
    for i, (t, k) in enumerate([(7, 0), (31, 1)]):
        col = [0, 1][i] + k                           # player i's control k in the joint u
        h = 1e-2

        def J(s):
            alpha = np.zeros_like(pol.u_ref)
            alpha[t, col] = -s
            Xs, Us = problem.rollout(X[0], pol.u_ref, pol.x_ref, pol.P, alpha, zero)
            return problem.costs(Xs, Us, zero)[i]
        fd2 = (J(h) - 2 * J(0) + J(-h)) / h ** 2
        fd1 = (J(h) - J(-h)) / (2 * h)
        assert abs(fd2 - H[i][t, k, k]) < 1e-6 * abs(H[i][t, k, k])
        assert abs(fd1 - grads[i][t, k]) < 1e-6 and abs(grads[i][t, k]) < 1e-9


def test_box_qp_equals_an_independent_bounded_solve():
    from scipy.optimize import minimize
    rng = np.random.default_rng(3)
    for _ in range(20):
        A = rng.standard_normal((3, 3))
        H, g = A @ A.T + 0.1 * np.eye(3), 3 * rng.standard_normal(3)
        lo, hi = -rng.uniform(0.1, 1, 3), rng.uniform(0.1, 1, 3)
        x, free, L = box_qp(H, g, lo, hi)
        ref = minimize(lambda v: 0.5 * v @ H @ v + g @ v, np.zeros(3), jac=lambda v: H @ v + g,
                       bounds=list(zip(lo, hi)), method="L-BFGS-B", options={"gtol": 1e-12,
                                                                            "ftol": 1e-15})
        assert np.max(np.abs(x - ref.x)) < 1e-6
        assert np.all((x >= lo) & (x <= hi)) and np.allclose(L @ L.T, H[np.ix_(free, free)])
    assert box_qp(-np.eye(2), np.ones(2), -np.ones(2), np.ones(2)) is None   # not convex


def test_bounded_ilqr_equals_the_bounded_qp_and_the_nlp():
    sc, system, params, z0 = lunar(bound=1.0)
    problem = system.problem
    res = solve_box_ilqr(problem, z0, params=params, lower=-1.0, upper=1.0)
    X, U, J = dense_qp(problem, z0, params, bounds=(-1.0, 1.0))    # independent bounded QP
    assert res.converged and abs(res.cost - J) / J < 1e-12
    assert np.max(np.abs(res.U - U)) < 1e-8 and np.max(np.abs(res.U)) <= 1.0
    assert np.sum(np.abs(np.abs(res.U) - 1.0) < 1e-12) >= 3          # the bound is active
    nlp = DemonstrationNLP(problem, options=NLPOptions(tolerance=1e-12), **system.nlp_constraints())
    plan_ = solve_nlp(nlp, z0, params=params)
    assert plan_.converged and abs(res.cost - plan_.cost) / J < 1e-8 and np.max(np.abs(res.U - plan_.U)) < 1e-6
    free = solve_box_ilqr(problem, z0, params=params)                            # no bounds: the exact LQR
    assert abs(free.cost - dense_qp(problem, z0, params)[2]) / abs(free.cost) < 1e-12


def test_declared_bounds_hold_in_the_active_loop_and_violations_are_warnings(tmp_path, capsys):
    write(tmp_path, "bounded.py", BOUNDED)
    cfg = write(tmp_path, "b.yaml", "scenario: bounded.py\nrho1: 1.0\nrho2: 4.0\nplots: false\n"
                "theta_schedule:\n  - {t: 0, theta: [25.0]}\n  - {t: 20, theta: [50.0]}\n")
    res = run_experiment(load_config(cfg))
    assert np.max(np.abs(res.runs["active"].u[:, 0])) <= 2.0          # box-constrained iLQR
    assert np.max(np.abs(res.runs["passive"].u[:, 0])) > 2.5          # the game policy is not
    viol = [d for d in res.diagnostics if d.code == "bound_violation"]
    assert res.valid and {d.model for d in viol} == {"passive", "complete"}
    assert all(d.level == "warning" and d.player == "human" and d.t == 0 for d in viol)
    assert main(["run", str(cfg), "--out", str(tmp_path / "o1")]) == 0
    assert main(["run", str(cfg), "--out", str(tmp_path / "o2"), "--strict"]) == 3
    out = capsys.readouterr().out
    assert out.index("model ") < out.index("warning: [bound_violation]")
    # a path constraint iLQR cannot keep: warned for the active loop, naming what can
    cfg.write_text(cfg.read_text() + "models: [active]\nparameters: {speed_limit: 3.0}\n")
    res = run_experiment(load_config(cfg))
    (d,) = [d for d in res.diagnostics if d.code == "bound_violation"]
    assert d.model == "active" and "speed_limit" in d.message and "nlp_receding" in d.message
    assert d.value > 0.5 and d.t is not None


def test_contraction_factor_is_propositions_quantity_and_divergence_is_an_error():
    cfg = load_config(REPO / "configs" / "h2_lunar_lander.yaml")
    cfg.models = ["passive"]
    res = run_experiment(cfg)
    K = res.game.theta_gain(res.scenario, 0)[:, 0, 0]                    # ∂π¹_t/∂θ
    alpha = res.scenario.players[1].estimator.step
    info = next(d for d in res.diagnostics if d.code == "estimator_contraction")
    assert abs(info.value - np.max(np.abs(1 - 2 * alpha * K ** 2))) < 1e-12
    cfg.parameters = {"mle_step": 3.0}                                  # far above Prop. 1's bound
    res = run_experiment(cfg)
    assert not res.valid
    unstable = next(d for d in res.diagnostics if d.code == "estimator_unstable")
    assert unstable.level == "warning" and unstable.value > 1 and unstable.player == "autopilot"
    div = [d for d in res.diagnostics if d.code == "diverging"]
    assert div and all(d.level == "error" and d.model == "passive" for d in div)


@pytest.mark.parametrize("config", ["h2_lunar_lander.yaml", "h4_furniture_theta_0.3.yaml"])
def test_closed_form_error_maps_equal_the_belief_updates_jacobian(config):
    """I − 2αKᵀK (gradient MLE) and Σ_{t+1}Σ_t⁻¹ (Gaussian) = the CasADi Jacobian of the belief
    update along the replayed run, also under actuation noise; the Gaussian factor is the
    covariance ratio."""
    from intentdemo.experiment.pipeline import prepare
    from intentdemo.experiment.verify import _replay_jacobians, contraction_factors, error_maps
    cfg = load_config(REPO / "configs" / config)
    cfg.models = ["passive"]
    setup = prepare(cfg, config)
    cfg.noise.sigma = {p.name: 0.05 for p in setup.scenario.players}
    run = run_experiment(cfg).runs["passive"]
    closed = error_maps(setup.system, setup.game.policy, setup.params, run)
    _, Jr = _replay_jacobians(setup.system)(setup.system.z0(run.x[0], run.theta_true[0]),
                                            run.u.T, setup.params.T)
    d = setup.scenario.d
    generic = np.asarray(Jr).T.reshape(closed.shape[0], -1, d, d).transpose(0, 1, 3, 2)
    assert np.max(np.abs(closed - generic)) < 1e-10
    if run.covs is not None:
        cov = run.covs[:, 0, 0, 0]
        assert np.max(np.abs(contraction_factors(closed)[:, 0] - cov[1:] / cov[:-1])) < 1e-12


def test_non_finite_cost_is_an_error_naming_model_and_step():
    sc = load_scenario("lunar_lander")
    game = solve_game(sc)
    T = sc.horizon
    stage = np.ones((T + 1, 2))
    stage[17, 1] = np.inf
    run = Run("passive", np.arange(T + 1) * sc.dt, game.result.X[:, :4], game.result.U,
              np.full((T + 1, 1, 1), 25.0), None, np.full((T + 1, 1), 25.0), stage, np.zeros(T), 0,
              Labels.of(sc))
    (d,) = divergence(sc, game, {"passive": run})
    assert d.code == "non_finite" and d.level == "error" and (d.model, d.player, d.t) == \
        ("passive", "autopilot", 17) and not valid([d])
    run.stage_cost[17, 1] = 1.0
    assert divergence(sc, game, {"passive": run}) == []


def test_a_game_without_uncertain_player_runs_and_says_the_models_coincide(tmp_path, capsys):
    write(tmp_path, "certain.py", CERTAIN)
    cfg = write(tmp_path, "c.yaml", "scenario: certain.py\nrho1: 1.0\nrho2: 1.0\n")
    assert main(["run", str(cfg), "--out", str(tmp_path / "out"), "--strict"]) == 0
    d = json.loads((tmp_path / "out" / "results.json").read_text())
    (info,) = [x for x in d["diagnostics"] if x["code"] == "no_uncertain_player"]
    assert d["valid"] and info["level"] == "info" and info["value"] < 1e-9
    assert (tmp_path / "out" / "trajectory.png").is_file() and (tmp_path / "out" / "costs.png").is_file()
    assert not (tmp_path / "out" / "estimates.png").exists()


def test_sweep_table_and_summary_carry_the_diagnostics(tmp_path):
    cfg = write(tmp_path, "s.yaml", "scenario: lunar_lander\nrho1: 1.0\nrho2: 4.0\nplots: false\n"
                "models: [active, passive]\nsweep:\n  grid:\n    parameters.mle_step: [0.3, 3.0]\n")
    report = run_sweep(load_config(cfg), tmp_path / "out", workers=1)
    rows = {(int(r["point"]), r["model"]): r for r in read_table(report.table)}
    assert rows[(0, "passive")]["diagnostics"] == "" and rows[(0, "passive")]["valid"] == "True"
    assert set(rows[(1, "passive")]["diagnostics"].split(";")) >= {"estimator_unstable", "diverging"}
    assert rows[(1, "passive")]["valid"] == "False" and report.invalid == [1]
    assert "verification: 1 invalid points" in report.summary and "diverging: 1 points" in report.summary
    assert main(["sweep", str(cfg), "--out", str(tmp_path / "out")]) == EXIT_INVALID_POINTS  # resumed: same verdict


def test_the_best_response_view_is_the_built_unilateral_problem():
    """UnilateralView (the game's maps composed with the others' laws by the chain rule) equals
    the separately built unilateral_problem on platooning: rollouts, costs, LQ approximation."""
    from intentdemo.experiment.pipeline import prepare
    from intentdemo.solvers.nash_check import UnilateralView, unilateral_problem
    setup = prepare(load_config(REPO / "configs" / "h3_platooning.yaml"), "h3")
    problem, policy, eq = game_problem(setup.scenario), setup.game.policy, setup.game.result
    rng = np.random.default_rng(0)
    for i in range(len(problem.control_sizes)):
        view, built = UnilateralView(problem, policy, i), unilateral_problem(problem, i)
        Ui = eq.U[:, view.own] + 0.1 * rng.standard_normal((problem.horizon, view.m))
        zeros = np.zeros_like(eq.X), np.zeros((problem.horizon, view.m, problem.n)), 0 * Ui
        X1, U1 = view.rollout(eq.X[0], Ui, *zeros, None)
        X2, U2 = built.rollout(eq.X[0], Ui, *zeros, policy.flat())
        assert np.max(np.abs(X1 - X2)) < 1e-12
        assert abs(view.costs(X1, U1, None)[0] - built.costs(X2, U2, policy.flat())[0]) < 1e-9
        a, b = view.lq_approximation(X1, U1, None), built.lq_approximation(X2, U2, policy.flat())
        for key in b:
            assert np.max(np.abs(a[key] - b[key])) <= 1e-12 * max(1.0, np.max(np.abs(b[key]))), key


def test_comparison_carries_the_verification(tmp_path):
    """comparison.json: valid and diagnostics; an NLP start that stops at its iteration limit while
    another converges is a check_not_converged warning, not an error."""
    cfg = write(tmp_path, "cmp.yaml", "scenario: furniture\nparameters: {theta: [1.1]}\nplots: false\n"
                "compare:\n  starts: [cold, warm_primal_dual]\n  closed_loop: []\n"
                "solver:\n  nlp: {max_iterations: 2}\n")
    assert main(["compare", str(cfg), "--out", str(tmp_path / "out")]) == 0
    d = json.loads((tmp_path / "out" / "comparison.json").read_text())
    assert d["valid"] and "local_nash" in {x["code"] for x in d["diagnostics"]}
    (warn,) = [x for x in d["diagnostics"] if x["level"] == "warning"]
    assert warn["code"] == "check_not_converged" and warn["model"] == "nlp cold"
    assert main(["compare", str(cfg), "--out", str(tmp_path / "out"), "--strict"]) == 3
