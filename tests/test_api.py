"""The public API: one solver convention and one result base for every solver; typed runs with
named access, the results.json round trip and save; intentdemo.run/compare/sweep and settings
checked in Python exactly as in YAML; extension seams (an interaction model, an estimator and a
demonstration method defined in this file only); the solvers' logs."""

import dataclasses
import inspect
import json
import logging
import subprocess
import sys

import numpy as np
import pytest

import intentdemo
from intentdemo import ConfigError, ExperimentConfig, IntentDemoError, SolverError, load_results
from intentdemo.cli import main
from intentdemo.experiment.config import SolverConfig, load_config
from intentdemo.experiment.pipeline import (DEMONSTRATION_METHODS, DemonstrationMethod, register_method,
                                   run_experiment)
from intentdemo.games.equilibrium import game_problem
from intentdemo.model.interaction import MODELS, InteractionModel, register_model
from intentdemo.io.results import write_json
from intentdemo.model.scenario import load_scenario
from intentdemo.solvers.box_ilqr import solve_box_ilqr
from intentdemo.solvers.ilqgames import ILQGamesResult, solve_ilqgames
from intentdemo.solvers.ilqr import ILQROptions, ILQRResult, solve_ilqr
from intentdemo.solvers.nlp import NLPResult, solve_nlp
from intentdemo.solvers.result import SolverResult
from intentdemo.studies.sweep import plan, run_point

from conftest import REPO

SOLVERS = [solve_ilqgames, solve_ilqr, solve_box_ilqr, solve_nlp]
BASE = ["X", "U", "cost", "converged", "status", "reason", "iterations", "time_s", "history"]


@pytest.mark.parametrize("solver", SOLVERS, ids=lambda f: f.__name__)
def test_every_solver_has_the_one_signature(solver):
    params = list(inspect.signature(solver).parameters.values())
    P, K = inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY
    empty = inspect.Parameter.empty
    assert [(p.name, p.kind, p.default) for p in params[:5]] == [
        ("problem", P, empty), ("x0", P, empty), ("params", K, None), ("init", K, None),
        ("options", K, None)]
    # anything beyond the convention is an optional keyword (iLQGames' linearization, the
    # NLP's from_step)
    assert all(p.kind == K and p.default is not empty for p in params[5:])


@pytest.mark.parametrize("result", [ILQGamesResult, ILQRResult, NLPResult], ids=lambda c: c.__name__)
def test_every_result_extends_the_one_base(result):
    assert issubclass(result, SolverResult)
    names = [f.name for f in dataclasses.fields(result)]
    assert names[:len(BASE)] == BASE
    assert [f.name for f in dataclasses.fields(SolverResult)] == BASE


def test_invalid_init_raises_naming_the_problem_and_not_converged_is_a_result():
    sc = load_scenario("lunar_lander")
    prob = game_problem(sc)
    x0 = np.concatenate([sc.x0, sc.theta_true])
    with pytest.raises(SolverError, match=r"lunar_lander_game: init must be"):
        solve_ilqgames(prob, x0, init=np.zeros(3))
    from intentdemo.solvers.ilqgames import ILQGamesOptions
    res = solve_ilqgames(prob, x0, options=ILQGamesOptions(max_iterations=1))
    assert not res.converged and res.status == "iteration limit" and "iteration limit" in res.reason
    with pytest.raises(SolverError, match="single-player"):
        solve_ilqr(prob, x0)


# -- typed runs, results.json round trip, save ------------------------------------------------------
def _without_times(d):
    """A results.json without its wall times (every key ending in _s): the deterministic part."""
    if isinstance(d, dict):
        return {k: _without_times(v) for k, v in d.items() if not k.endswith("_s")}
    return d


def test_runs_answer_to_the_scenario_names():
    res = run_experiment(load_config(REPO / "configs" / "h4_furniture_theta_1.1.yaml"))
    sc, run = res.scenario, res.runs["active"]
    T = sc.horizon
    for k, name in enumerate(sc.state_names):
        assert np.array_equal(run.x[name], run.x[:, k]) and run.x[name].shape == (T + 1,)
    for name, sl in zip([p.name for p in sc.players], sc.control_slices()):
        assert np.array_equal(run.u[name], run.u[:, sl]) and run.u[name].shape == (T, sl.stop - sl.start)
    robot = run.estimate["robot"]
    assert np.array_equal(robot.mean, run.means[:, 0, :]) and robot.cov.shape == (T + 1, 1, 1)
    assert np.array_equal(robot.mean[sc.theta_names[0]], run.means[:, 0, 0])
    assert res.runs["complete"].estimate["robot"].cov is None
    assert np.array_equal(run.theta_true[:, 0], run.theta_true[sc.theta_names[0]])
    for i, p in enumerate(sc.players):
        assert run.total_cost[p.name] == pytest.approx(run.stage_cost[p.name].sum(), rel=1e-14)
        assert run.total_cost[p.name] == run.total_cost[i]
    with pytest.raises(KeyError, match="no 'py' here"):
        run.x["py"]
    assert type(run.x - run.x) is np.ndarray and type(run.x[:, 0]) is np.ndarray


def _shipped_results():
    """(name, results.json content) of every shipped config: a run, or a sweep's first point."""
    for path in sorted((REPO / "configs").glob("*.yaml")):
        cfg = load_config(path)
        cfg.plots = False
        if cfg.sweep.active:
            point = plan(cfg, path.name)[0]
            out = run_point(point.config, point.where)
            assert out["ok"], out.get("error")
            yield path.name, {"sweep": {"index": 0}} | out["result"], None
        else:
            res = run_experiment(cfg, path.name)
            yield path.name, res.to_dict(), res


def test_load_results_round_trips_every_shipped_config(tmp_path):
    names = []
    for name, data, res in _shipped_results():
        path = tmp_path / f"{name}.json"
        write_json(data, path)
        loaded = load_results(path)
        assert loaded.to_dict() == json.loads(path.read_text()), name
        assert set(loaded.runs) == set(data["models"])
        if res is not None:                           # the same typed runs as in memory
            for model, run in res.runs.items():
                again = loaded.runs[model]
                assert again.to_dict() == json.loads(json.dumps(run.to_dict()))
                for a in ("t", "x", "u", "means", "theta_true", "stage_cost", "total_cost"):
                    assert np.array_equal(getattr(again, a), getattr(run, a)), (name, model, a)
                assert (again.covs is None) == (run.covs is None)
                assert list(again.x.names) == list(run.x.names)
        names.append(name)
    assert len(names) == len(list((REPO / "configs").glob("*.yaml")))


def test_load_results_reads_a_file_written_before_the_typed_api():
    """tests/data/results_prop2_format1.json: written by intentdemo before the named access."""
    path = REPO / "tests" / "data" / "results_prop2_format1.json"
    loaded = load_results(path)
    assert loaded.to_dict() == json.loads(path.read_text())
    run = loaded.runs["active"]
    assert run.u["human"].shape == (loaded.scenario["horizon"], 1)
    assert run.total_cost["human"] == loaded.metrics["active"]["total_cost"]["human"]
    assert run.estimate["autopilot"].cov is None


def test_load_results_names_what_is_wrong(tmp_path):
    (tmp_path / "x.json").write_text('{"scenario": {}}')
    with pytest.raises(IntentDemoError, match=r"x.json: not a results.json \(no key 'models'\)"):
        load_results(tmp_path / "x.json")
    with pytest.raises(IntentDemoError, match="cannot read results file"):
        load_results(tmp_path / "missing.json")


def test_save_writes_what_the_cli_writes(tmp_path):
    config = REPO / "configs" / "prop2_lunar_lander.yaml"
    assert main(["run", str(config), "--out", str(tmp_path / "cli")]) == 0
    run_experiment(load_config(config), str(config)).save(tmp_path / "api")
    files = {p.name for p in (tmp_path / "cli").iterdir()}
    assert files == {p.name for p in (tmp_path / "api").iterdir()} and "results.json" in files
    assert (tmp_path / "cli" / "config.yaml").read_text() == (tmp_path / "api" / "config.yaml").read_text()
    cli, api = (_without_times(json.loads((tmp_path / d / "results.json").read_text()))
                for d in ("cli", "api"))
    assert cli == api


# -- one call, settings validated in Python ---------------------------------------------------------
@pytest.mark.parametrize("kwargs,match", [
    (dict(rho2=-1), r"ExperimentConfig: key 'rho2': must be in \[0, inf\), got -1.0"),
    (dict(rho2="fast"), r"ExperimentConfig: key 'rho2': expected a number, got 'fast'"),
    (dict(models=["active", "clever"]), r"ExperimentConfig: key 'models': unknown model 'clever'"),
    (dict(solver={"game": {"max_iterations": 2.5}}),
     r"ExperimentConfig: key 'solver.game.max_iterations': expected an integer, got 2.5"),
    (dict(solver=SolverConfig(demonstration=ILQROptions(max_iterations="many"))),
     r"key 'solver.demonstration.max_iterations': expected an integer, got 'many'"),
    (dict(metrics={"convergence_fraction": 2}), r"key 'metrics.convergence_fraction': must be in"),
])
def test_settings_built_in_python_are_checked_like_yaml(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        ExperimentConfig(**kwargs)


def test_the_same_message_from_python_yaml_and_overrides(tmp_path):
    (tmp_path / "c.yaml").write_text("scenario: lunar_lander\nrho2: -1\n")
    messages = []
    for make in (lambda: ExperimentConfig(scenario="lunar_lander", rho2=-1),
                 lambda: load_config(tmp_path / "c.yaml"),
                 lambda: intentdemo.run("h2_lunar_lander", rho2=-1),
                 lambda: intentdemo.run({"scenario": "lunar_lander", "rho2": -1}),
                 lambda: intentdemo.run(ExperimentConfig(scenario="lunar_lander"), rho2=-1)):
        with pytest.raises(ConfigError) as info:
            make()
        messages.append(str(info.value).split(": ", 1)[1])
    assert len(set(messages)) == 1, messages
    cfg = ExperimentConfig(scenario="lunar_lander")
    cfg.rho2 = -1.0                        # changed after construction: checked before solving
    with pytest.raises(ConfigError, match="rho2"):
        intentdemo.run(cfg)


def test_one_call_run_equals_the_config_file_run():
    res = intentdemo.run("h2_lunar_lander", rho2=8, **{"noise.seed": 3})
    cfg = load_config(REPO / "configs" / "h2_lunar_lander.yaml")
    cfg.rho2, cfg.noise.seed = 8.0, 3
    ref = run_experiment(cfg)
    assert _without_times(res.to_dict()) | {"provenance": None} == \
        _without_times(ref.to_dict()) | {"provenance": None}
    again = intentdemo.run(res.config)          # an ExperimentConfig, and a mapping
    assert _without_times(again.to_dict()["models"]) == _without_times(res.to_dict()["models"])
    with pytest.raises(ConfigError, match="override solver.game.max_iter=3: unknown key"):
        intentdemo.run("h2_lunar_lander", **{"solver.game.max_iter": 3})
    with pytest.raises(ConfigError, match="sweep' block"):
        intentdemo.run("h3_platooning_regret")


def test_one_call_compare_and_sweep(tmp_path):
    comp = intentdemo.compare("h2_lunar_lander", **{"compare.closed_loop": [],
                                                    "compare.starts": ["warm_primal_dual"]})
    assert comp.nlp["warm_primal_dual"].converged
    report = intentdemo.sweep("h1_bimanual_ratio_sweep", tmp_path / "sw", workers=1, plots=False,
                              **{"sweep.grid": {"ratio": [1.0]}})
    assert report.points == 1 and not report.failed and report.table.is_file()


# -- extension seams: a model, an estimator and a demonstration method defined here only -----------
@pytest.fixture
def frozen_model():
    """A 4th interaction model, "frozen beliefs": player 1 plays its FNE policy, the uncertain
    players act on their estimates, which never update."""
    model = register_model(InteractionModel("frozen", teaches=False, informed=False, learns=False))
    yield model
    del MODELS[model.name]


def test_a_fourth_interaction_model_runs_through_run_and_results(tmp_path, frozen_model):
    res = intentdemo.run("h2_lunar_lander", models=["passive", "frozen", "complete"])
    res.save(tmp_path)
    data = load_results(tmp_path)
    assert set(data.runs) == {"passive", "frozen", "complete"} and "frozen" in data.metrics
    assert "regret" in data.metrics["frozen"]
    sc, run = res.scenario, data.runs["frozen"]
    prior = sc.players[1].estimator.initial_state(sc.d)
    assert np.all(run.estimate["autopilot"].mean == prior)             # never updated
    human, pilot = (res.game.player_policy(sc, i) for i in (0, 1))
    theta = run.theta_true
    for t in range(sc.horizon):                                       # the model's semantics
        x = run.x[t]
        assert np.allclose(run.u["human"][t], human(t, np.concatenate([x, theta[t]])), atol=1e-12)
        assert np.allclose(run.u["autopilot"][t], pilot(t, np.concatenate([x, prior])), atol=1e-12)
    assert np.max(np.abs(run.x - data.runs["passive"].x)) > 1.0        # learning matters
    assert not res.demonstration                                       # nobody teaches: no solve


ESTIMATOR_SCENARIO = '''
import casadi as ca
from intentdemo import ScenarioBuilder
from intentdemo.model.estimators import GradientMLE

PARAMETERS = {"step": 0.2}


class NormalisedMLE(GradientMLE):
    """θ̂⁺ = θ̂ − α/(1 + ‖x‖²) ∇‖u¹ − π¹(x; θ̂)‖²: a gradient step normalised by the state."""

    kind = "normalised_mle"

    def update(self, b, x, u1, predict, d):
        return b - self.step / (1 + ca.sumsqr(x)) * ca.gradient(ca.sumsqr(u1 - predict(b)), b)


def build(p):
    sc = ScenarioBuilder("tug", dt=0.1, horizon=30)
    pos, vel = sc.state("pos vel")
    goal, = sc.intent("goal")
    a1, = sc.player("leader", "a")
    a2, = sc.player("helper", "a", estimator=NormalisedMLE(step=p["step"], initial=[0.0]))
    sc.discrete_dynamics([pos + 0.1 * vel, vel + 0.1 * (a1 + a2)])
    sc.cost("leader", stage=(pos - goal) ** 2 + a1 ** 2, terminal=10 * (pos - goal) ** 2)
    sc.cost("helper", stage=(pos - goal) ** 2 + 2 * a2 ** 2)
    return sc.build(x0=[0.0, 0.0], theta=[1.0])
'''


def test_a_new_estimator_sees_the_state_and_runs_through_run(tmp_path):
    (tmp_path / "tug.py").write_text(ESTIMATOR_SCENARIO)
    res = intentdemo.run({"scenario": str(tmp_path / "tug.py"), "rho2": 2.0, "plots": False})
    res.save(tmp_path / "out")
    data = load_results(tmp_path / "out")
    sc, alpha = res.scenario, 0.2
    law, K = res.game.player_policy(sc, 0), res.game.theta_gain(sc, 0)
    for model in ("active", "passive"):
        run = data.runs[model]
        mean = run.estimate["helper"].mean
        assert np.max(np.abs(np.diff(mean[:, 0]))) > 1e-3                   # it does learn
        for t in range(sc.horizon):             # the recursion, from the state and u¹ in the file
            x, u1 = run.x[t], run.u["leader"][t]
            residual = u1 - law(t, np.concatenate([x, mean[t]]))
            expected = mean[t] + 2 * alpha / (1 + x @ x) * K[t].T @ residual
            assert np.allclose(mean[t + 1], expected, rtol=0, atol=1e-10), (model, t)


def test_a_new_demonstration_method_is_one_registration():
    """Open loop: player 1 replays iLQR's planned controls. Without noise or a change of θ* the
    closed loop stays on the plan, so the run equals the feedback law's."""
    register_method(DemonstrationMethod("open_loop", lambda setup, cfg, demo, where:
                                        (lambda t, z: demo.U[t])))
    try:
        runs = {m: intentdemo.run("prop2_lunar_lander", models=["active"],
                                  **{"solver.demonstration_method": m}).runs["active"]
                for m in ("ilqr", "open_loop")}
    finally:
        del DEMONSTRATION_METHODS["open_loop"]
    assert np.max(np.abs(runs["ilqr"].x - runs["open_loop"].x)) < 1e-9
    with pytest.raises(ConfigError, match="unknown method 'open_loop'"):
        ExperimentConfig(solver={"demonstration_method": "open_loop"})


# -- logging ------------------------------------------------------------------------------------------
def test_solvers_log_a_fixed_width_iteration_table(caplog):
    sc = load_scenario("furniture")
    with caplog.at_level(logging.DEBUG, logger="intentdemo"):
        res = solve_ilqgames(game_problem(sc), np.concatenate([sc.x0, sc.theta_true]))
    lines = [r.getMessage() for r in caplog.records if r.name == "intentdemo.ilqgames"]
    assert lines[0] == "iLQGames furniture_game"
    header = lines[1].split()
    assert header[:3] == ["iter", "step", "change"] and header[-2:] == ["xreg", "ureg"]
    rows = [line for line in lines[2:] if line.split()[0].isdigit()]
    assert len(rows) == res.iterations and len({len(line) for line in lines[1:-1]}) == 1
    assert [int(r.split()[0]) for r in rows] == list(range(1, res.iterations + 1))
    costs = [float(v) for v in rows[-1].split()[3:3 + len(sc.players)]]
    assert np.allclose(costs, res.cost, rtol=1e-6)              # the row's costs are the result's
    assert lines.count(lines[1]) == -(-res.iterations // 10)   # the header every 10 rows
    assert lines[-1].startswith("iLQGames furniture_game: converged at iteration")
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="intentdemo"):   # off: no rows, no costs
        quiet = solve_ilqgames(game_problem(sc), np.concatenate([sc.x0, sc.theta_true]))
    assert not caplog.records and "costs" not in quiet.history[-1]
    assert np.array_equal(quiet.X, res.X)


VERBOSE = """
from intentdemo.games.belief_system import BeliefSystem
from intentdemo.games.equilibrium import solve_game
from intentdemo.model.scenario import load_scenario
from intentdemo.solvers.ilqr import ILQROptions, solve_ilqr
sc = load_scenario("lunar_lander")
system, game = BeliefSystem(sc, 1.0, 4.0), solve_game(sc)
solve_ilqr(system.problem, system.z0(), params=system.parameters(game.policy),
           options=ILQROptions(verbose=True))
"""


def test_verbose_shows_the_table_without_configuring_logging():
    proc = subprocess.run([sys.executable, "-c", VERBOSE], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.splitlines()
    assert lines[0] == "iLQR lunar_lander_demo" and lines[1].split() == [
        "iter", "cost", "step", "decrease", "ureg"] and lines[2].split()[0] == "1"
    assert "iLQGames" not in proc.stderr          # only the verbose solver, only its table


def test_cli_verbosity(tmp_path, capsys):
    config = REPO / "configs" / "prop2_lunar_lander.yaml"
    level = logging.getLogger("intentdemo").level
    assert main(["run", str(config), "--out", str(tmp_path / "a"), "-vv"]) == 0
    out = capsys.readouterr()
    assert "iLQGames lunar_lander_game" in out.err and " iter " in out.err and "ρ1" in out.out
    assert main(["-v", "run", str(config), "--out", str(tmp_path / "b")]) == 0
    out = capsys.readouterr()
    assert "iLQR lunar_lander_demo: converged" in out.err and " iter " not in out.err
    assert main(["run", str(config), "--out", str(tmp_path / "c"), "-q"]) == 0
    out = capsys.readouterr()
    assert out.out == "" and out.err == "" and (tmp_path / "c" / "results.json").is_file()
    assert logging.getLogger("intentdemo").level == level       # restored after each command
