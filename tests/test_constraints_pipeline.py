"""Hard constraints through the package (issue 23, the integration): ``sc.constraint`` and its
bad declarations, the constrained game in the pipeline, player 1's demonstration subject to its
constraints (iLQR by the augmented Lagrangian, the NLP with terminal constraints, the two
compared), the θ-gains of the AL fixed point, warm-started families, the verification (local
constrained best responses, active constraints, violations along every closed loop) and the
bad input of the issue (an infeasible start, NaN in g). The solver layer's own tests are
tests/test_constrained_games.py."""

import dataclasses
import json

import numpy as np
import pytest

from intentdemo.cli import main
from intentdemo.experiment.config import load_config
from intentdemo.experiment.pipeline import run_experiment
from intentdemo.experiment.verify import hard_constraints
from intentdemo.games.belief_system import BeliefSystem
from intentdemo.games.equilibrium import GameOptions, game_problem, solve_game
from intentdemo.games.sensitivity import theta_gain
from intentdemo.io.errors import ConfigError, ScenarioError, SolverError
from intentdemo.model.scenario import load_scenario
from intentdemo.solvers.ilqr import solve_ilqr
from intentdemo.solvers.nash_check import verify_equilibrium
from intentdemo.solvers.nlp import DemonstrationNLP
from intentdemo.studies.compare import run_comparison

#: a leader and a follower on a line: the follower (uncertain about the goal θ) keeps a gap of
#: ``gap`` behind the leader (shared), the leader its speed limit (its own), the follower a
#: braking limit (its own); a linear-quadratic game with linear constraints
CORRIDOR = '''
"""Corridor: a leader and a follower on a line; the follower keeps its distance and learns the goal."""
import casadi as ca
from intentdemo import GradientMLE, ScenarioBuilder

PARAMETERS = {"theta": [3.0], "gap": 1.0, "speed_limit": 2.0, "x0": [0.0, 0.0, -1.5, 0.0],
              "declare": "", "infeasible": False, "nan": False}

def build(p):
    sc = ScenarioBuilder("corridor", dt=0.2, horizon=20)
    p1, v1, p2, v2 = sc.state("p1 v1 p2 v2")
    goal, = sc.intent("goal")
    a1, = sc.player("leader", "a")
    a2, = sc.player("follower", "a", estimator=GradientMLE(step=0.5, initial=[2.0]))
    sc.continuous_dynamics([v1, a1, v2, a2], method="euler")
    sc.cost("leader", stage=(p1 - goal) ** 2 + a1 ** 2, terminal=10 * (p1 - goal) ** 2 + v1 ** 2)
    sc.cost("follower", stage=(p2 - goal) ** 2 + a2 ** 2, terminal=10 * (p2 - goal) ** 2 + v2 ** 2)
    sc.constraint("gap", p["gap"] - (p1 - p2), when="both")
    sc.constraint("speed", v1 - p["speed_limit"], players="leader")
    sc.constraint("braking", -a2 - 5.0, players=["follower"])
    if p["infeasible"]:
        sc.constraint("start", 0.5 - p1, players="leader")
    if p["nan"]:
        sc.constraint("root", ca.sqrt(p1 - 1.0) - 1.0, players="leader")
    if p["declare"]:
        exec(p["declare"])
    return sc.build(x0=p["x0"], theta=p["theta"])
'''

CONFIG = """
scenario: corridor.py
rho1: 1.0
rho2: 2.0
models: [active, complete]
plots: false
"""


@pytest.fixture
def corridor(tmp_path):
    (tmp_path / "corridor.py").write_text(CORRIDOR)
    (tmp_path / "corridor.yaml").write_text(CONFIG)
    return tmp_path


def scenario(folder, **parameters):
    return load_scenario(str(folder / "corridor.py"), parameters)


# -- the scenario API ------------------------------------------------------------------------------
@pytest.mark.parametrize("declare, message", [
    ("sc.constraint('row', ca.horzcat(p1, p2))", "constraint 'row': g has shape (1, 2): give a "
                                                 "scalar or a column"),
    ("sc.constraint('who', p1, players='stranger')", "constraint 'who': unknown player 'stranger' "
                                                    "(players: leader, follower"),
    ("sc.constraint('twice', p1, players=['leader', 'leader'])", "players must be distinct"),
    ("sc.constraint('free', ca.SX.sym('q') - p1)", "constraint 'free' uses undeclared or disallowed "
                                                  "symbols ['q']"),
    ("sc.constraint('end', a1 - 1.0, when='terminal')", "constraint 'end': holds at the end "
                                                       "(when='terminal') but g depends on controls"),
    ("sc.constraint('when', p1, when='always')", "constraint 'when': when must be one of stage, "
                                                "terminal, both"),
    ("sc.constraint('gap', p1)", "constraint 'gap': declared twice"),
    ("sc.constraint('', p1)", "a constraint's name must be a non-empty string"),
])
def test_a_bad_declaration_is_a_scenario_error_naming_the_scenario_and_constraint(
        corridor, declare, message):
    with pytest.raises(ScenarioError, match="scenario 'corridor'") as info:
        scenario(corridor, declare=declare)
    assert message in str(info.value)
    assert "corridor.py, line" in str(info.value)       # (the file's own line, as every error)


def test_the_constraints_reach_the_game_and_player_1s_demonstration(corridor):
    """On x̃ = (x, θ) in the game with player indices; in z-space, with the others playing their
    laws, the shared and player 1's own constraints in the demonstration problem (not the
    follower's braking limit), and in the NLP one row per component, the terminal ones at z_T."""
    sc = scenario(corridor)
    assert [(c.name, c.players, c.when) for c in sc.constraints] == [
        ("gap", None, "both"), ("speed", (0,), "stage"), ("braking", (1,), "stage")]
    game = game_problem(sc)
    assert [(c.name, c.players) for c in game.constraints] == [("gap", None), ("speed", (0,)),
                                                              ("braking", (1,))]
    system = BeliefSystem(sc, 1.0, 2.0)
    assert [(c.name, c.players, c.when) for c in system.constraints] == [
        ("gap", None, "both"), ("speed", None, "stage")]
    assert [c.name for c in system.problem.constraints] == ["gap", "speed"]
    kw = system.nlp_constraints()
    assert [c.name for c in kw["path_constraints"]] == ["gap", "speed"]
    assert [c.name for c in kw["terminal_constraints"]] == ["gap"]
    nlp = DemonstrationNLP(system.problem, **kw)
    assert nlp.layout.nT == 1 and nlp.layout.row(nlp.layout.n_g - 1) == ("terminal", 20, 0)
    z = np.r_[0.3, 0.0, -0.5, 0.0, 2.0, 3.0]           # the gap: 1 − (0.3 + 0.5) = 0.2
    assert float(kw["terminal_constraints"][0].h(z)) == pytest.approx(0.2)


# -- a constrained experiment ----------------------------------------------------------------------
def test_a_constrained_run_is_valid_keeps_its_constraints_and_records_them(corridor):
    res = run_experiment(load_config(corridor / "corridor.yaml"), "corridor.yaml")
    codes = {d.code: d for d in res.diagnostics}
    assert res.valid and not [d for d in res.diagnostics if d.level != "info"], res.diagnostics
    assert "local constrained best response" in codes["local_nash"].message
    assert "'gap' at t = " in codes["active_constraints"].message
    for run in res.runs.values():
        gap = run.x[:, 0] - run.x[:, 2]
        assert gap.min() >= 1.0 - 1e-4 and run.x[:-1, 1].max() <= 2.0 + 1e-4
    d = res.to_dict()
    assert [c["name"] for c in d["scenario"]["constraints"]] == ["gap", "speed", "braking"]
    assert d["scenario"]["constraints"][1]["players"] == ["leader"]
    game = d["solver"]["game"]
    assert game["status"] == "converged" and game["max_violation"] <= 1e-4
    assert set(game["constraints"]["gap"]["penalty"]) == {"leader", "follower"}
    assert game["constraints"]["gap"]["active_steps"]
    assert list(d["solver"]["demonstration"]["constraints"]) == ["gap", "speed"]
    assert d["solver"]["demonstration"]["constraints"]["gap"]["penalty"].keys() == {"leader"}


def test_the_unconstrained_demonstration_would_break_the_gap(corridor):
    """Without its constraints player 1's plan (against the same game laws) closes the gap: the
    constrained one keeps it (the demonstration never buys information by breaking it)."""
    res = run_experiment(load_config(corridor / "corridor.yaml"), "corridor.yaml")
    system = BeliefSystem(scenario(corridor), 1.0, 2.0)
    plain = solve_ilqr(dataclasses.replace(system.problem, constraints=()), system.z0(),
                       params=system.parameters(res.game.policy))
    assert np.min(plain.X[:, 0] - plain.X[:, 2]) < 1.0 - 1e-3
    assert np.min(res.demonstration.X[:, 0] - res.demonstration.X[:, 2]) >= 1.0 - 1e-4


def test_a_passive_run_that_breaks_the_gap_is_invalid_and_named(corridor):
    """The follower acting on its wrong estimate (passive) closes the gap: a constraint_violation
    error naming the model, the constraint, the step and the amount."""
    res = run_experiment(load_config(corridor / "corridor.yaml",
                                     {"models": ["active", "passive", "complete"]}), "c")
    bad = [d for d in res.diagnostics if d.code == "constraint_violation"]
    assert not res.valid and [d.model for d in bad] == ["passive"]
    run = res.runs["passive"]
    gap = 1.0 - (run.x[:, 0] - run.x[:, 2])
    assert bad[0].t == int(np.argmax(gap)) and bad[0].value == pytest.approx(gap.max())
    assert bad[0].message.startswith(f"passive: constraint 'gap' (shared) is violated by "
                                     f"{gap.max():.3g} at t = {bad[0].t}")


# -- bad input -------------------------------------------------------------------------------------
def test_an_infeasible_start_is_an_invalid_result_naming_the_constraint_and_step(corridor, capsys):
    """'start' (p1 ≥ 0.5 at every step) fails at t = 0 whatever anybody does: the run is written,
    marked invalid, every solve and closed loop naming the constraint and t = 0."""
    assert main(["run", str(corridor / "corridor.yaml"), "--out", str(corridor / "out"),
                 "--set", "parameters.infeasible=true"]) == 1
    out = capsys.readouterr().out
    assert out.startswith("INVALID RESULT")
    d = json.loads((corridor / "out" / "results.json").read_text())
    assert d["valid"] is False and d["solver"]["game"]["status"] == "infeasible"
    start = [x for x in d["diagnostics"] if x["code"] == "constraint_violation"
             and "constraint 'start'" in x["message"]]
    assert {x["model"] for x in start} == {None, "active", "complete"}
    assert all(x["t"] == 0 and x["value"] == pytest.approx(0.5) and x["player"] == "leader"
               for x in start)
    game = next(x for x in start if x["message"].startswith("the game equilibrium"))
    assert "no iterate was ever feasible" in game["message"]
    assert "player 1's demonstration plan: constraint 'start' (of 'leader') is violated by 0.5 " \
           "at t = 0" in out


def test_nan_in_g_is_an_error_naming_the_constraint_and_step(corridor, capsys):
    assert main(["run", str(corridor / "corridor.yaml"), "--out", str(corridor / "nan"),
                 "--set", "parameters.nan=true"]) == 1
    err = capsys.readouterr().err
    assert "constraint 'root' is nan at step t = 0 (component 0): g must be finite" in err
    assert (corridor / "nan" / "error.txt").is_file()


def test_penalty_settings_out_of_order_are_a_config_error(corridor):
    with pytest.raises(ConfigError, match="'solver.demonstration.initial_penalty' and "
                                          "'solver.demonstration.penalty_max'"):
        load_config(corridor / "corridor.yaml", {"solver.demonstration.initial_penalty": 10.0,
                                                 "solver.demonstration.penalty_max": 1.0})
    with pytest.raises(ConfigError, match="key 'solver.game.penalty_scaling': must be in"):
        load_config(corridor / "corridor.yaml", {"solver.game.penalty_scaling": 1.0})


# -- θ-gains and families of the constrained equilibrium -------------------------------------------
def test_theta_gains_differentiate_the_al_fixed_point_with_the_multipliers_fixed(corridor):
    """All four methods at the last inner solve's (λ, μ): the tangent sweep's residual is that
    fixed point's (≈ 0; at other multipliers it would not be), and lq, implicit, implicit_gmres
    and fd agree on this LQ game with linear constraints (its augmented game is LQ on the active
    set), the gap's active steps included."""
    sc = scenario(corridor)
    problem = game_problem(sc)
    game = solve_game(sc, problem=problem)
    res = game.result
    assert res.converged and res.inner_problem is not None
    assert res.multipliers["gap"][0]["stage"].max() > 0
    gains = {m: theta_gain(problem, res, sc.n, m, GameOptions()) for m in
             ("lq", "implicit", "implicit_gmres", "fd")}
    assert gains["implicit"].residual < 1e-8 and gains["implicit_gmres"].residual < 1e-8
    scale = np.max(np.abs(gains["fd"].K))
    for m in ("lq", "implicit", "implicit_gmres"):
        np.testing.assert_allclose(gains[m].K, gains["fd"].K, atol=1e-6 * scale, rtol=0)


def test_a_warm_start_from_a_neighbour_starts_at_its_multipliers_and_penalties(corridor):
    """A game warm-started from another's result (the grid family's nodes) starts at its
    penalties and needs fewer outer iterations than a cold solve; the grid family builds."""
    sc = scenario(corridor)
    problem = game_problem(sc)
    first = solve_game(sc, theta=[3.0], problem=problem)
    cold = solve_game(sc, theta=[3.1], problem=problem)
    warm = solve_game(sc, theta=[3.1], problem=problem, init=first.result)
    assert warm.result.converged and cold.result.converged
    assert warm.result.history[0]["penalty"] == max(max(v.values())
                                                    for v in first.result.penalties.values())
    assert cold.result.history[0]["penalty"] == 1.0
    assert warm.result.outer_iterations < cold.result.outer_iterations
    cfg = load_config(corridor / "corridor.yaml", {"solver.game.expansion": "grid",
                                                   "solver.game.grid_nodes": 3,
                                                   "solver.game.grid_range": [2.0, 3.5]})
    res = run_experiment(cfg, "grid")
    assert res.valid and res.timing["expansion_nodes"] == [2.0, 2.75, 3.5]


# -- the NLP against the constrained iLQR ----------------------------------------------------------
def test_the_nlp_and_the_al_ilqr_agree_on_the_constrained_demonstration(corridor):
    """Both enforce the gap (stage and terminal) and the speed limit: with the AL tolerance
    below the NLP's, the objectives agree to 1e-8 relative and both plans keep the gap."""
    cfg = load_config(corridor / "corridor.yaml", {"solver.demonstration.constraint_tolerance":
                                                   1e-9, "compare.starts": ["cold", "warm_primal"],
                                                   "compare.closed_loop": ["tvlqr"]})
    comp = run_comparison(cfg, "compare")
    assert comp.constraints["hard_constraints"] == ["gap", "speed"]
    assert comp.constraints["ilq_max_violation"] <= 1e-9
    assert abs(comp.relative_gap) < 1e-8
    best = comp.nlp[comp.best]
    assert best.converged and np.min(best.X[:, 0] - best.X[:, 2]) >= 1.0 - 1e-8
    assert best.X[-1, 0] - best.X[-1, 2] == pytest.approx(1.0, abs=1e-7)   # active at the end
    assert not [d for d in comp.diagnostics if d.code == "constraint_violation"]


def test_a_closed_loop_where_g_is_not_finite_is_named_and_the_unconstrained_check_refuses(
        corridor):
    """A g finite along the equilibrium but not along an executed run (√ of a negative number
    off the nominal): a constraint_violation naming the model, the constraint and the step; the
    unconstrained Nash test refuses a constrained game (its test is the constrained one)."""
    sc = scenario(corridor, declare="sc.constraint('root', ca.sqrt(p1 + 10.0) - 10.0)")
    game = solve_game(sc)
    res = run_experiment(load_config(corridor / "corridor.yaml", {"parameters.declare":
                         "sc.constraint('root', ca.sqrt(p1 + 10.0) - 10.0)"}), "root")
    run = res.runs["active"]
    run.x[7, 0] = -11.0
    bad = hard_constraints(sc, game, {"active": run}, 1e-4)
    assert [d.code for d in bad] == ["constraint_violation"] and bad[0].model == "active"
    assert "active: constraint 'root' is nan at step t = 7 (component 0)" in bad[0].message
    with pytest.raises(SolverError, match="verify_equilibrium ignores constraints.*use "
                                          "constrained_gains"):
        verify_equilibrium(game.problem, game.policy, game.result.X[0], game.result.X,
                           game.result.U)
