"""The information structure of an experiment (``solver.game.information``, docs/information.md):
open-loop as well as feedback Nash for the game, the learners' family and its θ-gain, the Nash
check, and learners assuming the other structure (``learners_information``). The learners'
belief updates are replayed in numpy from equilibria solved independently (the LQ recursions of
the solver layer, or iLQGames itself), the bad inputs' messages pinned."""

import numpy as np
import pytest

from intentdemo import ConfigError, SolverError, api
from intentdemo.cli import main
from intentdemo.experiment import verify
from intentdemo.experiment.config import load_config
from intentdemo.experiment.pipeline import prepare, run_experiment
from intentdemo.games.equilibrium import GameOptions, GameSolution, game_problem
from intentdemo.solvers.ilqgames import solve_ilqgames
from intentdemo.solvers.lq.open_loop import lq_open_loop_nash
from intentdemo.solvers.lq.riccati import lq_feedback_nash

PAIRS = [("feedback", None), ("open_loop", None), ("feedback", "open_loop"),
         ("open_loop", "feedback")]


def structures(information, learners=None, **more):
    return {"solver.game.information": information,
            "solver.game.learners_information": learners, "plots": False, **more}


def experiment(config, information, learners=None, **more):
    return run_experiment(load_config(config, structures(information, learners, **more)))


@pytest.mark.parametrize("key, value", [("information", "closed"),
                                        ("learners_information", "closed_loop")])
def test_an_unknown_structure_is_a_config_error_naming_the_key(key, value):
    with pytest.raises(ConfigError, match=rf"key 'solver\.game\.{key}': unknown value '{value}' "
                                          r"\(use feedback, open_loop\)"):
        load_config("h2_lunar_lander.yaml", {f"solver.game.{key}": value})
    with pytest.raises(ConfigError, match=rf"key 'solver\.game\.{key}'"):
        GameOptions(**{key: value}).validate()


def untimed(metrics: dict) -> dict:
    """The metrics without their times."""
    return {m: {k: v for k, v in d.items() if not k.endswith("_s")} for m, d in metrics.items()}


def test_feedback_is_the_default_bit_for_bit():
    """Unset, ``information: feedback`` and ``learners_information: feedback`` are one run."""
    runs = [run_experiment(load_config("h2_lunar_lander.yaml", over)) for over in
            ({}, structures("feedback"), structures("feedback", "feedback"))]
    for res in runs[1:]:
        assert res.families is None and res.game.result.information == "feedback"
        for model, run in res.runs.items():
            ref = runs[0].runs[model]
            assert all(np.array_equal(getattr(run, k), getattr(ref, k))
                       for k in ("x", "u", "means", "stage_cost"))
        assert untimed(res.metrics) == untimed(runs[0].metrics)


def lq_laws(sc):
    """The lunar lander's FNE and OLNE laws over x̃ = (x, θ) from the LQ recursions of the solver
    layer, independent of the experiment's solves: u = −P_t (x̃ − X̄_t) − α_t about the
    zero-control rollout X̄ (the game is LQ: exact for every x̃), and X̄."""
    pr = game_problem(sc)
    T = pr.horizon
    X, U = pr.rollout(np.concatenate([sc.x0, sc.theta_true]), np.zeros((T, pr.m)),
                      np.zeros((T + 1, pr.n)), np.zeros((T, pr.m, pr.n)), np.zeros((T, pr.m)),
                      pr.zero_parameters())
    lq = pr.lq_approximation(X, U, pr.zero_parameters())
    return {"feedback": lq_feedback_nash(lq, pr.control_sizes),
            "open_loop": lq_open_loop_nash(lq, pr.control_sizes)}, X


@pytest.mark.parametrize("information, learners", PAIRS)
def test_mle_learners_read_player_1_through_the_structure_they_assume(information, learners):
    """Lunar lander (LQ, gradient MLE): in passive play player 1 executes the law of the structure
    played at θ*, the autopilot acts with the law of the structure it assumes at its estimate, and
    its estimate moves by θ̂⁺ = θ̂ + 2α Kᵀ(u¹ − π¹(x; θ̂)) with π¹ and K = ∂π¹/∂θ of the assumed
    structure: replayed in numpy from the LQ recursions."""
    res = experiment("h2_lunar_lander.yaml", information, learners)
    sc, run = res.scenario, res.runs["passive"]
    (laws, nominal), n = lq_laws(sc), sc.n
    played, assumed = laws[information], laws[learners or information]
    p1, p2 = sc.control_slices()
    alpha = sc.players[1].estimator.step
    theta_hat = run.means[0, 0].copy()
    for t in range(sc.horizon):
        x = run.x[t]

        def law(gains, theta, rows):
            return (-gains.P[t, rows] @ (np.concatenate([x, theta]) - nominal[t])
                    - gains.alpha[t, rows])

        assert np.allclose(run.u[t, p1], law(played, run.theta_true[t], p1), rtol=0, atol=1e-9)
        assert np.allclose(run.u[t, p2], law(assumed, theta_hat, p2), rtol=0, atol=1e-9)
        K = -assumed.P[t, p1, n:]
        theta_hat = theta_hat + 2 * alpha * K.T @ (run.u[t, p1] - law(assumed, theta_hat, p1))
        assert np.allclose(run.means[t + 1, 0], theta_hat, rtol=1e-10, atol=1e-9), t
    assert res.valid
    nash = {d.code for d in res.diagnostics if "nash" in d.code}
    assert nash == {"local_nash" if information == "feedback" else "local_open_loop_nash"}


def test_gaussian_learners_read_player_1_through_the_structure_they_assume():
    """Furniture (nonlinear, Gaussian belief), the human plays feedback Nash and the robot assumes
    open loop: its Kalman update is replayed with the OLNE's realisation solved by iLQGames."""
    res = experiment("h4_furniture_theta_1.1.yaml", "feedback", "open_loop")
    sc, run = res.scenario, res.runs["passive"]
    assert res.families is not None and len(res.families[0].nodes) == 1
    olne = solve_ilqgames(game_problem(sc), np.concatenate([sc.x0, sc.theta_true]),
                          options=res.config.solver.game, information="open_loop").policy
    fne = res.game.policy
    p1, n = sc.control_slices()[0], sc.n
    mu, cov = run.means[0, 0].copy(), run.covs[0, 0].copy()
    for t in range(sc.horizon):
        x, u1 = run.x[t], run.u[t, p1]
        assert np.allclose(u1, fne(t, np.concatenate([x, sc.theta_true]))[p1], rtol=0, atol=1e-12)
        G = -olne.P[t, p1, n:]
        S = np.eye(u1.size) + G @ cov @ G.T
        gain = np.linalg.solve(S, G @ cov).T
        mu = mu + gain @ (u1 - olne(t, np.concatenate([x, mu]))[p1])
        cov = cov - gain @ G @ cov
        assert np.allclose(run.means[t + 1, 0], mu, rtol=1e-9, atol=1e-12), t
        assert np.allclose(run.covs[t + 1, 0], cov, rtol=1e-9, atol=1e-12), t
    # what the wrong assumption costs there, against learners that assume the structure played
    right = experiment("h4_furniture_theta_1.1.yaml", "feedback")
    assert not np.allclose(right.runs["passive"].means, run.means, atol=1e-3)


def test_platooning_olne_does_not_depend_on_the_lane():
    """Platooning: the human's lane target enters only the human's cost, through the cars it cannot
    move with its own sequence when the others' are fixed, so the OLNE does not depend on θ (every
    θ-gain is 0) and OLNE learners never move their beliefs (passive), whatever is played; FNE
    learners do."""
    for information, learners in (("open_loop", None), ("feedback", "open_loop"),
                                  ("open_loop", "feedback")):
        res = experiment("h3_platooning.yaml", information, learners)
        olne = res.game.policy if information == "open_loop" else res.families[0].nodes[0]
        assert np.all(olne.P[:, :, res.scenario.n:] == 0)
        means = res.runs["passive"].means
        moved = np.max(np.abs(means - means[0]))
        assert (moved == 0) == ((learners or information) == "open_loop"), (information, learners)


def test_learners_structure_reaches_every_family_expansion(tmp_path):
    """prior and grid families are the learners' structure's equilibria too: on the LQ lunar lander
    every expansion gives the truth expansion's runs (the equilibrium is affine in θ)."""
    runs = {}
    for expansion in ("truth", "prior", "grid"):
        res = experiment("h2_lunar_lander.yaml", "feedback", "open_loop",
                         **{"solver.game.expansion": expansion,
                            "solver.game.grid_range": [20.0, 55.0]})
        runs[expansion] = res.runs
    for expansion in ("prior", "grid"):
        for model, run in runs[expansion].items():
            assert np.allclose(run.means, runs["truth"][model].means, atol=1e-8)
            assert np.allclose(run.x, runs["truth"][model].x, atol=1e-8)


def test_the_open_loop_nash_check_of_an_experiment_names_a_non_equilibrium():
    """The check of an OLNE game is the open-loop one: the FNE presented as an OLNE fails it with a
    message in open-loop words."""
    cfg = load_config("h2_lunar_lander.yaml", structures("open_loop"))
    setup = prepare(cfg, "test")
    assert {d.code for d in setup.diagnostics} == {"local_open_loop_nash"}
    fne = solve_ilqgames(game_problem(setup.scenario), setup.game.result.X[0])
    fne.information = "open_loop"
    wrong = verify.nash(setup.scenario, game_problem(setup.scenario),
                        GameSolution(fne.policy, setup.game.theta, fne, setup.game.gain))
    errors = [d for d in wrong if d.level == "error"]
    assert errors and {d.code for d in errors} == {"not_local_open_loop_nash"}
    assert any("not a local open-loop Nash equilibrium: player" in d.message and
               "by changing its own control sequence alone, the others' sequences fixed"
               in d.message for d in errors)


SINGULAR = """
from intentdemo import ScenarioBuilder, GradientMLE
PARAMETERS = {}
def build(p):
    sc = ScenarioBuilder("parallel", dt=0.1, horizon=10)
    x, = sc.state("x")
    goal, = sc.intent("goal")
    a, = sc.player("one", "a")
    b, = sc.player("two", "b", estimator=GradientMLE(0.1, [0.0]))
    sc.discrete_dynamics([x])                    # nobody moves the state
    sc.cost("one", stage=0.5 * (a + b - goal) ** 2, terminal=x ** 2)
    sc.cost("two", stage=(a + b) ** 2, terminal=x ** 2)
    return sc.build(x0=[1.0], theta=[1.0])
"""


def test_an_open_loop_game_without_equilibrium_names_the_step(tmp_path):
    """The players' reaction lines are parallel at every step: no OLNE; the error names the
    problem, the recursion and the step."""
    (tmp_path / "parallel.py").write_text(SINGULAR)
    with pytest.raises(SolverError, match=r"parallel_game: the open-loop Nash recursion produced "
                                          r"non-finite gains at step t = 9"):
        api.run({"scenario": str(tmp_path / "parallel.py"), "models": ["passive"],
                 "plots": False}, **{"solver.game.information": "open_loop"})


@pytest.mark.parametrize("key", ["information", "learners_information"])
def test_open_loop_under_hard_constraints_is_refused_naming_the_key(key):
    """The augmented-Lagrangian iLQGames solves for feedback Nash equilibria only."""
    with pytest.raises(ConfigError, match=rf"constrained_intersection.yaml: key 'solver\.game\.{key}': "
                                          r"the game .* has hard constraints, which are solved for a "
                                          r"feedback Nash equilibrium only"):
        api.run("constrained_intersection.yaml", **{f"solver.game.{key}": "open_loop"})


def test_reproduce_runs_named_checks_and_names_an_unknown_one(tmp_path, capsys):
    assert main(["reproduce", "--only", "information", "nope", "--out", str(tmp_path)]) == 2
    assert ("--only: unknown check 'nope' (checks: h1, h2, h3, h4, prop1, prop2, belief_models, "
            "intents_2d, information)") in capsys.readouterr().err
