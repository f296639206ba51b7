"""Equilibria that hold (issue 25): saddle points of iLQGames escaped to verified local Nash
equilibria, several starts and the choice among their equilibria, and a game that does not
converge as a result. The escape's best responses and the final verdicts are checked against an
independent best response by Ipopt (the multiple-shooting NLP of the player's problem against the
others' feedback laws, :func:`~intentdemo.solvers.nash_check.unilateral_problem`)."""

import dataclasses
import json
import time

import numpy as np
import pytest

from intentdemo.cli import main
from intentdemo.experiment.config import load_config
from intentdemo.experiment.pipeline import build_scenario, prepare, run_experiment
from intentdemo.games import verified
from intentdemo.games.equilibrium import game_problem, solve_game
from intentdemo.games.verified import DISTINCT_TOLERANCE, distance, solve_verified_game
from intentdemo.io.errors import ConfigError, SolverError
from intentdemo.io.results import load_results
from intentdemo.io.sweep_table import read_table
from intentdemo.solvers.ilqgames import solve_ilqgames
from intentdemo.solvers.nash_check import (NASH_TOLERANCE, OFF_SADDLE_ITERATIONS, best_response,
                                           unilateral_problem, verify_equilibrium)
from intentdemo.solvers.nlp import DemonstrationNLP, NLPOptions, solve_nlp
from intentdemo.studies.sweep import EXIT_INVALID_POINTS

from conftest import REPO

#: the two points of h3_platooning_regret where iLQGames stops at a saddle (θ*, start_seed)
SADDLES = {12: (0.18888888888888888, 2), 25: (0.2777777777777778, 5)}


def h3_point(theta, seed, **game):
    cfg = load_config(REPO / "configs" / "h3_platooning_regret.yaml")
    cfg.sweep.grid = {}
    cfg.plots = False
    cfg.parameters = {"theta": [theta], "start_seed": seed}
    cfg.solver.game = dataclasses.replace(cfg.solver.game, **game)
    return cfg


def game_of(cfg):
    sc = build_scenario(cfg, "test")
    return sc, game_problem(sc)


def ipopt_best_response(problem, policy, x0, player, U_own):
    """Player ``player``'s best response by Ipopt, started at its controls ``U_own``."""
    nlp = DemonstrationNLP(unilateral_problem(problem, player), options=NLPOptions(tolerance=1e-12))
    params = policy.flat()
    res = solve_nlp(nlp, x0, params=params, init=nlp.rollout_start(x0, params, U_own, "given"))
    assert res.converged, res.reason
    return res


@pytest.mark.parametrize("point", sorted(SADDLES))
def test_a_saddle_point_is_escaped_to_a_verified_equilibrium(point):
    """iLQGames alone stops at a profile where av2's own-control Hessian is indefinite; the
    escape's best response is a local optimum (Ipopt started there finds nothing more), the
    restart ends at a profile that passes the check, and there Ipopt finds no player gaining."""
    cfg = h3_point(*SADDLES[point])
    sc, problem = game_of(cfg)
    x0 = np.concatenate([sc.x0, sc.theta_true])
    plain = solve_game(sc, options=cfg.solver.game, problem=problem)
    first = verify_equilibrium(problem, plain.policy, x0, plain.result.X, plain.result.U)
    assert plain.result.converged and first.deviators() == [1] and not first.positive_definite[1]
    game = solve_verified_game(sc, sc.theta_true, cfg.solver.game, problem)
    (escape,) = game.search.escapes
    br = escape.best_response
    assert escape.player == 1 and escape.verified and br.converged and br.bounded
    assert br.relative_gain > max(first.gains[1].relative_gain, 0.01)    # beyond the check's bound
    # the best response is a local optimum: Ipopt, started at it, lowers it by no more than 1e-8
    own = slice(sum(sc.control_sizes[:1]), sum(sc.control_sizes[:2]))
    ref = ipopt_best_response(problem, plain.policy, x0, 1, br.U[:, own])
    assert ref.cost <= br.cost + 1e-9 * abs(br.cost) and br.cost - ref.cost < 1e-8 * abs(br.cost)
    assert np.array_equal(game.result.X, game.search.starts[0].result.X)
    assert not game.check.deviators() and np.all(game.check.curvature > 0)
    assert np.all(escape.costs_after == game.result.cost) and escape.costs_after[1] < br.equilibrium_cost
    # independent verdict at the escaped profile: no player gains by Ipopt from its controls
    for i, sl in enumerate(sc.control_slices()):
        ref = ipopt_best_response(problem, game.policy, x0, i, game.result.U[:, sl])
        J = game.result.cost[i]
        assert (J - ref.cost) / max(1.0, abs(J)) < NASH_TOLERANCE, (i, J, ref.cost)


def test_a_run_at_a_saddle_point_is_valid_and_records_its_escape(tmp_path):
    cfg = h3_point(*SADDLES[25])
    res = run_experiment(cfg)
    assert res.valid and not [d for d in res.diagnostics if d.level != "info"], res.diagnostics
    (info,) = [d for d in res.diagnostics if d.code == "nash_escape"]
    assert info.player == "av2" and info.value == pytest.approx(0.1055, abs=5e-4)
    assert "verified local Nash equilibrium" in info.message
    saved = res.save_data(tmp_path)
    (escape,) = saved.blocks["solver"]["game"]["escapes"]
    assert escape["player"] == "av2" and escape["verified"] and escape["attempt"] == 1
    assert escape["costs_after"]["av2"] < escape["costs_before"]["av2"]
    assert load_results(tmp_path).blocks["solver"]["game"]["escapes"] == [escape]
    # no escape allowed: the documented failure, not_local_nash (the gain is the check's bound)
    stuck = run_experiment(h3_point(*SADDLES[25], escape_attempts=0))
    assert not stuck.valid and {d.code for d in stuck.diagnostics if d.level == "error"} == {"not_local_nash"}
    assert not [d for d in stuck.diagnostics if d.code == "nash_escape"]


def test_a_passing_check_costs_one_solve_and_changes_nothing(monkeypatch):
    """starts = 1 and a check that passes: one iLQGames solve, one check, no best response, and
    the laws of a plain solve bit for bit (also with the implicit θ-gain)."""
    calls = {"solve": 0, "check": 0}
    real_solve, real_check = verified.solve_profile, verified.verify_equilibrium

    def counting(name, real):
        def wrapped(*a, **k):
            calls[name] += 1
            return real(*a, **k)
        return wrapped

    monkeypatch.setattr(verified, "solve_profile", counting("solve", real_solve))
    monkeypatch.setattr(verified, "verify_equilibrium", counting("check", real_check))
    monkeypatch.setattr(verified, "best_response", lambda *a, **k: pytest.fail("best response"))
    for gain in ("lq", "implicit"):
        calls.update(solve=0, check=0)
        cfg = h3_point(0.1, 0, theta_gain=gain)
        sc, problem = game_of(cfg)
        game = solve_verified_game(sc, sc.theta_true, cfg.solver.game, problem)
        assert calls == {"solve": 1, "check": 1} and game.search.escapes == []
        plain = solve_game(sc, options=cfg.solver.game, problem=problem)
        assert np.array_equal(game.policy.P, plain.policy.P) and np.array_equal(game.result.X, plain.result.X)
        assert np.array_equal(game.gain.K, plain.gain.K)


def test_no_equilibrium_stays_not_local_nash_after_its_attempt(tmp_path):
    """The lander with a negative effort weight (the human's cost is unbounded below): the
    escape's best response is found unbounded within OFF_SADDLE_ITERATIONS, no restart, and
    the run stays not_local_nash, saying what was tried."""
    cfg = tmp_path / "neg.yaml"
    cfg.write_text("scenario: lunar_lander\nparameters: {human_effort_weight: -1.0}\n"
                   "rho1: 1.0\nrho2: 4.0\nplots: false\n")
    t0 = time.perf_counter()
    assert main(["run", str(cfg), "--out", str(tmp_path / "out")]) == 1
    elapsed = time.perf_counter() - t0
    d = json.loads((tmp_path / "out" / "results.json").read_text())
    (escape,) = d["solver"]["game"]["escapes"]
    assert escape["player"] == "human" and not escape["verified"] and escape["costs_after"] is None
    assert "unbounded below" in escape["outcome"] and "unbounded below" in escape["best_response"]
    assert f"iteration limit {OFF_SADDLE_ITERATIONS} reached" in escape["best_response"]
    nash = [x for x in d["diagnostics"] if x["code"] == "not_local_nash"]
    assert nash and all("after 1 escape attempt" in x["message"] for x in nash)
    print(f"negative-weight lander: {elapsed:.1f} s (the issue asks < 10 s)")


def test_best_response_of_a_convex_player_is_its_optimum_and_of_an_equilibrium_nothing():
    """At the lander's (LQ) equilibrium no player gains; with the others' laws moved, the best
    response from the equilibrium equals Ipopt's optimum."""
    sc = build_scenario(load_config(REPO / "configs" / "h2_lunar_lander.yaml"), "test")
    problem = game_problem(sc)
    game = solve_game(sc, problem=problem)
    x0 = game.result.X[0]
    for i in range(2):
        br = best_response(problem, game.policy, x0, i)
        assert br.U is None and br.relative_gain == 0.0 and br.bounded
    moved = dataclasses.replace(game.policy, u_ref=game.policy.u_ref + 0.5)
    br = best_response(problem, moved, x0, 1)
    X, U = problem.rollout(x0, moved.u_ref, moved.x_ref, moved.P, 0 * moved.u_ref,
                           problem.zero_parameters())
    ref = ipopt_best_response(problem, moved, x0, 1, U[:, 1:])
    assert br.converged and br.relative_gain > 1e-3 and abs(br.cost - ref.cost) < 1e-8 * abs(ref.cost)


def test_several_starts_report_distinct_equilibria_and_choose_by_the_rule():
    """Four starts at the first saddle point: every verified profile passes the check, profiles
    of one equilibrium lie within DISTINCT_TOLERANCE, distinct ones far apart; each rule picks
    what it says."""
    cfg = h3_point(*SADDLES[12], starts=4)
    sc, problem = game_of(cfg)
    game = solve_verified_game(sc, sc.theta_true, cfg.solver.game, problem)
    s = game.search
    assert len(s.starts) == 4 and all(o.converged for o in s.starts)
    assert len(s.equilibria) >= 2, [o.result.cost for o in s.starts]
    scale = max(1.0, float(np.max(np.abs(game.result.X))))
    for members in s.equilibria:
        assert all(s.starts[k].verified for k in members)
        assert all(distance(s.starts[a].result.X, s.starts[b].result.X) < DISTINCT_TOLERANCE * scale
                   for a in members for b in members)
    D = s.distances
    assert np.allclose(D, D.T) and np.all(D[~np.eye(len(D), dtype=bool)] > 100 * DISTINCT_TOLERANCE * scale)
    totals = [float(np.sum(s.starts[e[0]].result.cost)) for e in s.equilibria]
    assert np.sum(game.result.cost) == min(totals)                    # lowest_total_cost
    first = solve_verified_game(sc, sc.theta_true, dataclasses.replace(cfg.solver.game, selection="first"),
                                problem)
    assert first.search.chosen == first.search.equilibria[0][0] == 0
    # warm start: the equilibrium at a neighbouring θ̄, and the rule closest to it
    warm_opt = dataclasses.replace(cfg.solver.game, warm_start_theta=[0.1], selection="closest_to_warm_start")
    warm_game = solve_verified_game(sc, sc.theta_true, warm_opt, problem)
    assert warm_game.search.starts[1].name.startswith("warm start")
    warm = solve_ilqgames(problem, np.concatenate([sc.x0, [0.1]]), options=cfg.solver.game)
    n = sc.n
    found = warm_game.search
    dist = {e[0]: distance(found.starts[e[0]].result.X[:, :n], warm.X[:, :n]) for e in found.equilibria}
    assert len(dist) >= 2 and dist[found.chosen] == min(dist.values())


def test_the_starts_reach_results_json_and_the_sweep_columns(tmp_path):
    cfg = h3_point(*SADDLES[12], starts=3)
    cfg.models = ["passive"]
    res = run_experiment(cfg)
    block = res.to_dict()["solver"]["game"]["equilibria"]
    assert block["rule"] == "lowest_total_cost" and len(block["starts"]) == 3
    assert len(block["found"]) == len(res.game.search.equilibria) and block["chosen"] is not None
    assert np.asarray(block["distances"]).shape == (len(block["found"]),) * 2
    (info,) = [d for d in res.diagnostics if d.code == "equilibria"]
    assert info.value == len(block["found"]) and "lowest_total_cost" in info.message
    path = tmp_path / "s.yaml"
    path.write_text("scenario: platooning\nrho1: 1.0\nrho2: 0.0\nplots: false\nmodels: [passive]\n"
                    "solver: {game: {initial_step: 0.5, max_iterations: 1000, starts: 2}}\n"
                    "parameters: {start_seed: 5}\n"
                    "sweep: {grid: {parameters.theta: [0.2777777777777778]}}\n")
    assert main(["sweep", str(path), "--out", str(tmp_path / "sw"), "--workers", "1"]) == 0
    (row,) = read_table(tmp_path / "sw" / "sweep.csv")
    assert row["escapes"] == "1" and row["equilibria"] == "1" and row["valid"] == "True"
    summary = (tmp_path / "sw" / "summary.txt").read_text()
    assert "escapes: 1 points reached their equilibrium by escaping a saddle point (1 escapes: points 0" in summary
    assert "equilibria: 1 points with 1 distinct verified equilibrium" in summary


def test_a_game_that_does_not_converge_is_an_invalid_result(tmp_path, capsys):
    cfg = tmp_path / "nc.yaml"
    cfg.write_text("scenario: lunar_lander\nsolver: {game: {max_iterations: 1}}\n")
    assert main(["run", str(cfg), "--out", str(tmp_path / "out"), "--animate"]) == 1
    out = capsys.readouterr().out
    assert out.startswith("INVALID RESULT") and "no closed loops" in out
    d = json.loads((tmp_path / "out" / "results.json").read_text())
    assert d["valid"] is False and d["models"] == {} and d["metrics"] == {}
    (nc,) = [x for x in d["diagnostics"] if x["code"] == "not_converged"]
    assert nc["level"] == "error" and "1 iterations, last step 1, residual" in nc["message"]
    config = load_config(cfg)
    sc = build_scenario(config, "t")
    res = solve_ilqgames(game_problem(sc), np.concatenate([sc.x0, sc.theta_true]),
                         options=config.solver.game)
    assert not res.converged and nc["value"] == res.residual > config.solver.game.tolerance
    assert res.residual == res.history[-1]["change"] * config.solver.game.initial_step / res.step
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["config.yaml", "results.json"]
    assert load_results(tmp_path / "out").runs == {}
    assert main(["plot", str(tmp_path / "out")]) == 0
    assert "holds no closed loops" in capsys.readouterr().out
    with pytest.raises(SolverError, match="did not converge"):   # compare and fit need a game
        prepare(config, "t")


def test_a_sweep_records_a_non_converged_point_as_invalid_and_says_so_last(tmp_path, capsys):
    path = tmp_path / "s.yaml"
    path.write_text("scenario: lunar_lander\nrho1: 1.0\nrho2: 4.0\nplots: true\n"
                    "models: [active, passive, complete]\n"
                    "sweep: {grid: {solver.game.max_iterations: [1, 100]}}\n")
    out = tmp_path / "sw"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1"]) == EXIT_INVALID_POINTS
    captured = capsys.readouterr()
    last = captured.err.strip().splitlines()[-1]
    assert last == (f"error: 1 of 2 points are not valid (not_converged: 1); see {out / 'summary.txt'} "
                    f"(exit {EXIT_INVALID_POINTS}: the sweep finished)")
    rows = read_table(out / "sweep.csv")
    bad = [r for r in rows if r["point"] == "0"]
    assert [(r["status"], r["model"], r["valid"], r["diagnostics"]) for r in bad] == \
        [("ok", "", "False", "not_converged")]
    assert {r["model"] for r in rows if r["point"] == "1"} == {"active", "passive", "complete"}
    assert (out / "sweep_metrics.png").is_file()
    assert main(["plot", str(out)]) == 0                           # re-drawn from the files
    assert "verification: 1 invalid points" in (out / "summary.txt").read_text()


@pytest.mark.parametrize("game, message", [
    ({"warm_start_theta": [0.1]}, "solver.game.starts ≥ 2"),
    ({"starts": 2, "selection": "closest_to_warm_start"}, "warm_start_theta"),
    ({"selection": "nearest"}, "unknown value 'nearest'"),
    ({"starts": 0}, "key 'solver.game.starts'"),
    ({"escape_attempts": -1}, "key 'solver.game.escape_attempts'"),
    ({"perturbation_scale": 0.0}, "key 'solver.game.perturbation_scale'"),
])
def test_bad_search_settings_are_named(game, message):
    from intentdemo.experiment.config import validate
    with pytest.raises(ConfigError, match=message):
        cfg = load_config(REPO / "configs" / "h3_platooning.yaml",
                          {f"solver.game.{k}": v for k, v in game.items()})
        validate(cfg, "test")


def test_a_warm_start_of_the_wrong_size_is_named_before_any_solve(monkeypatch):
    cfg = h3_point(0.1, 0, starts=2, warm_start_theta=[0.1, 0.2])
    monkeypatch.setattr(verified, "solve_profile", lambda *a, **k: pytest.fail("solved"))
    with pytest.raises(ConfigError, match="'solver.game.warm_start_theta' has 2 entries"):
        run_experiment(cfg, "test")


def test_continuation_starts_each_point_from_the_previous_theta():
    from intentdemo.studies.sweep import plan
    cfg = load_config(REPO / "configs" / "h3_platooning_regret.yaml")
    cfg.sweep.grid = {"parameters.theta": [0.1, 0.5, 0.9], "parameters.start_seed": [0, 1]}
    cfg.sweep.continuation = True
    with pytest.raises(ConfigError, match="sweep.continuation.*starts ≥ 2"):
        plan(cfg, "test")
    cfg.solver.game.starts = 2
    points = plan(cfg, "test")
    warm = {(p.values["parameters.theta"], p.values["parameters.start_seed"]):
            p.config["solver"]["game"]["warm_start_theta"] for p in points}
    assert warm == {(0.1, 0): [], (0.1, 1): [], (0.5, 0): [0.1], (0.5, 1): [0.1],
                    (0.9, 0): [0.5], (0.9, 1): [0.5]}


def test_a_constrained_game_is_solved_once_and_refuses_several_starts():
    """Hard constraints: one augmented-Lagrangian solve, no second-order check or escape (the
    constrained best responses check it, experiment.verify.constrained_nash); starts > 1 named."""
    cfg = load_config(REPO / "configs" / "h3_platooning_min_gap.yaml")
    sc, problem = game_of(cfg)
    assert problem.constraints
    game = solve_verified_game(sc, sc.theta_true, cfg.solver.game, problem)
    plain = solve_game(sc, options=cfg.solver.game, problem=problem)
    assert game.check is None and game.search.escapes == [] and len(game.search.starts) == 1
    assert np.array_equal(game.policy.P, plain.policy.P) and np.array_equal(game.result.X, plain.result.X)
    with pytest.raises(ConfigError, match="'solver.game.starts'.*hard constraints"):
        solve_verified_game(sc, sc.theta_true, dataclasses.replace(cfg.solver.game, starts=2), problem)


def test_an_open_loop_saddle_point_is_escaped_against_the_others_sequences():
    """In open loop (solver.game.information) the second saddle point is one too (av3's
    own-sequence Hessian indefinite): the escape's best response plays against the others'
    control sequences, the restart is an open-loop solve, and at its profile Ipopt over each
    player's own sequence (the others' fixed) gains nothing."""
    from intentdemo.solvers.open_loop_check import committed_sequences, verify_open_loop_equilibrium
    cfg = h3_point(*SADDLES[25], information="open_loop")
    sc, problem = game_of(cfg)
    x0 = np.concatenate([sc.x0, sc.theta_true])
    plain = solve_game(sc, options=cfg.solver.game, problem=problem)
    first = verify_open_loop_equilibrium(problem, x0, plain.result.X, plain.result.U)
    assert plain.result.information == "open_loop" and first.deviators()
    game = solve_verified_game(sc, sc.theta_true, cfg.solver.game, problem)
    (escape,) = game.search.escapes
    assert escape.verified and game.result.information == "open_loop" and not game.check.deviators()
    sequences = committed_sequences(game.result.X, game.result.U)
    for i, sl in enumerate(sc.control_slices()):
        ref = ipopt_best_response(problem, sequences, x0, i, game.result.U[:, sl])
        J = game.result.cost[i]
        assert (J - ref.cost) / max(1.0, abs(J)) < NASH_TOLERANCE, (i, J, ref.cost)
    res = run_experiment(cfg)
    assert res.valid and "local_open_loop_nash" in {d.code for d in res.diagnostics}
