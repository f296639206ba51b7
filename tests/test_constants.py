"""Constants κ of an ILQProblem (cost weights, ρ1, ρ2 as Function inputs): problems that differ
only in their values share the horizon maps, and give the results of the same problems built with
the numbers in the expressions."""

import shutil

import casadi as ca
import numpy as np
import pytest

from intentdemo.solvers.ilqgames import solve_ilqgames
from intentdemo.solvers.nash_check import UnilateralView, unilateral_problem
from intentdemo.solvers.problem import ILQProblem

needs_cc = pytest.mark.skipif(shutil.which("gcc") is None, reason="no C compiler")


def weighted_problem(w, symbolic: bool, jit: bool = False, name: str = "weighted", data: bool = True):
    """A 2-player nonlinear problem with cross terms and (``data``) per-step data p_t whose
    numbers w = (w₀, w₁, w₂) enter a stage cost, the other stage cost, a terminal cost and the
    dynamics: as constants κ (``symbolic``) or as numbers in the expressions."""
    x, u, p = ca.SX.sym("x", 3), ca.SX.sym("u", 3), ca.SX.sym("p", 2 if data else 0)
    pv = p if data else ca.SX.zeros(2)
    k = ca.SX.sym("w", 3) if symbolic else ca.DM(w)
    x_next = ca.vertcat(x[0] + 0.1 * ca.sin(x[1]) + 0.1 * u[0], x[1] + 0.1 * x[2] * u[1],
                        x[2] + k[2] * u[2] + pv[0])
    c1 = k[0] * ca.sumsqr(x - pv[1]) + ca.sumsqr(u[:2]) + x[0] * u[0] + 0.1 * x[1] ** 2 * u[2]
    c2 = (x[2] - 1) ** 2 + k[1] * u[2] ** 2 + x[1] * u[2] + 0.3 * u[0] * u[2]
    constants = dict(constants=k, constant_values=w) if symbolic else {}
    return ILQProblem(x, u, p, x_next, [c1, c2], [k[0] * ca.sumsqr(x), x[2] ** 4], [2, 1], 25,
                      name=name, jit=jit, **constants)


MAPS = ("_lq_eval", "_backward_eval", "_open_loop_backward_eval", "_rollout_eval",
        "_clamped_rollout_eval", "_costs_eval", "_feedforward", "_open_loop_feedforward")
W1, W2 = [1.0, 2.0, 0.1], [1.7, 0.35, 0.23]


def close(a, b, rel=1e-12):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return a.shape == b.shape and np.max(np.abs(a - b), initial=0.0) <= rel * max(1.0, np.max(np.abs(b), initial=0.0))


def test_problems_differing_in_constants_share_maps_and_equal_baked_numbers():
    rng = np.random.default_rng(3)
    X, U, Pm = rng.normal(size=(26, 3)), rng.normal(size=(25, 3)), rng.normal(size=(25, 2))
    one, two = weighted_problem(W1, True), weighted_problem(W2, True)
    assert one.fingerprint == two.fingerprint
    for name in MAPS:
        assert getattr(one, name) is getattr(two, name), name
    for w, pr in ((W1, one), (W2, two)):
        baked = weighted_problem(w, False)
        assert baked.fingerprint != pr.fingerprint
        lq, ref = pr.lq_approximation(X, U, Pm), baked.lq_approximation(X, U, Pm)
        assert all(close(lq[k], ref[k]) for k in ref)
        g, gr = pr.feedback_nash(X, U, Pm, 0.1, 0.2), baked.feedback_nash(X, U, Pm, 0.1, 0.2)
        assert close(g.P, gr.P) and close(g.alpha, gr.alpha)
        o, orf = pr.open_loop_nash(X, U, Pm, 0.1, 0.2), baked.open_loop_nash(X, U, Pm, 0.1, 0.2)
        assert close(o.P, orf.P) and close(o.alpha, orf.alpha)
        assert close(pr.costs(X, U, Pm), baked.costs(X, U, Pm))
        assert close(pr.inlined().costs(X, U, Pm), baked.costs(X, U, Pm))
        rollout = [q.rollout(X[0], U, X, g.P, g.alpha, Pm, lower=-0.5, upper=0.5) for q in (pr, baked)]
        assert close(rollout[0][0], rollout[1][0]) and close(rollout[0][1], rollout[1][1])
        z, v = X[4], U[4]
        assert close(pr.dynamics(z, v, Pm[4]), baked.dynamics(z, v, Pm[4]))
        assert close(pr.stage(z, v, Pm[4]), baked.stage(z, v, Pm[4]))
        assert close(pr.terminal(z), baked.terminal(z))
        ff, ffr = pr.feedforward(X[0], U.T, Pm.T), baked.feedforward(X[0], U.T, Pm.T)
        assert close(ff[0], ffr[0]) and close(ff[1], ffr[1])
        seeds = (rng.normal(size=3), rng.normal(size=(3, 25)), rng.normal(size=(2, 25)))
        jvp = [q.feedforward_jvp(X[0], U.T, Pm.T, *ff, *seeds) for q in (pr, baked)]
        assert close(jvp[0][0], jvp[1][0], 1e-10) and close(jvp[0][1], jvp[1][1], 1e-10)
        a, b = (solve_ilqgames(q, np.ones(3), params=Pm) for q in (pr, baked))
        assert a.converged and b.converged
        assert close(a.X, b.X, 1e-10) and close(a.cost, b.cost, 1e-10)
    # the two value sets give different problems: the values do reach the maps
    assert not close(one.costs(X, U, Pm), two.costs(X, U, Pm), 1e-3)


def test_best_responses_of_a_game_with_constants():
    """A game's unilateral problems carry its constants: at the game's values they are the
    best-response problems of the game with the numbers baked in, and the best-response view
    (the game's own maps) agrees with them."""
    rng = np.random.default_rng(4)
    game, baked = weighted_problem(W2, True, data=False), weighted_problem(W2, False, data=False)
    res = solve_ilqgames(game, np.ones(3))
    params = res.policy.flat()
    for i, own in enumerate((slice(0, 2), slice(2, 3))):
        built, ref = unilateral_problem(game, i), unilateral_problem(baked, i)
        assert built.fingerprint == unilateral_problem(weighted_problem(W1, True, data=False), i).fingerprint
        Ui = res.U[:, own] + 0.1 * rng.standard_normal((25, own.stop - own.start))
        zeros = np.zeros((26, 3)), np.zeros((25, Ui.shape[1], 3)), 0 * Ui
        X, U = built.rollout(res.X[0], Ui, *zeros, params)
        Xr, Ur = ref.rollout(res.X[0], Ui, *zeros, params)
        assert close(X, Xr) and close(U, Ur)
        assert close(built.costs(X, U, params), ref.costs(Xr, Ur, params))
        lq, lr = built.lq_approximation(X, U, params), ref.lq_approximation(Xr, Ur, params)
        assert all(close(lq[k], lr[k]) for k in lr)
        view = UnilateralView(game, res.policy, i)
        Xv, Uv = view.rollout(res.X[0], Ui, *zeros, None)
        assert close(Xv, X) and close(view.costs(Xv, Uv, None), built.costs(X, U, params), 1e-10)


def test_bad_constants_are_named_errors():
    x, u = ca.SX.sym("x"), ca.SX.sym("u")
    k = ca.SX.sym("k", 2)
    args = (x, u, ca.SX(0, 1), x + u, [k[0] * x ** 2 + u ** 2], [k[1] * x ** 2], [1], 5)
    with pytest.raises(ValueError, match="toy: 2 constants .* but 1 constant_values"):
        ILQProblem(*args, name="toy", constants=k, constant_values=[1.0])
    with pytest.raises(ValueError, match=r"toy: constant k_1 has the non-finite value inf"):
        ILQProblem(*args, name="toy", constants=k, constant_values=[1.0, np.inf])
    with pytest.raises(ValueError, match="toy: constants must be a column of distinct SX symbols"):
        ILQProblem(*args, name="toy", constants=2 * k, constant_values=[1.0, 1.0])
    with pytest.raises(RuntimeError):                # κ used but not declared: free symbols
        _ = ILQProblem(*args, name="toy").fingerprint


@needs_cc
def test_compiled_maps_are_shared_across_constant_values(tmp_path, monkeypatch):
    """With jit the maps are compiled once for both value sets and equal the default's."""
    monkeypatch.setenv("INTENTDEMO_CACHE", str(tmp_path / "cache"))
    rng = np.random.default_rng(6)
    X, U, Pm = rng.normal(size=(26, 3)), rng.normal(size=(25, 3)), rng.normal(size=(25, 2))
    one, two = (weighted_problem(w, True, jit=True, name="weighted_jit") for w in (W1, W2))
    assert one._backward_eval is two._backward_eval and one._costs_eval is two._costs_eval
    compiled = sorted(p.name for p in (tmp_path / "cache").iterdir())
    for w, pr in ((W1, one), (W2, two)):
        plain = weighted_problem(w, True)
        g, gr = pr.feedback_nash(X, U, Pm), plain.feedback_nash(X, U, Pm)
        assert np.array_equal(g.P, gr.P) and np.array_equal(g.alpha, gr.alpha)
        assert np.array_equal(pr.costs(X, U, Pm), plain.costs(X, U, Pm))
    assert sorted(p.name for p in (tmp_path / "cache").iterdir()) == compiled   # nothing new


def test_belief_systems_differing_in_rho_share_the_demonstration_maps():
    """ρ1, ρ2 are constants of the demonstration problem: systems at two ratios share its maps,
    and each gives the costs, gains and iLQR solve of the problem with ρ baked in."""
    from intentdemo import load_scenario
    from intentdemo.games.belief_system import BeliefSystem
    from intentdemo.games.equilibrium import solve_game
    from intentdemo.solvers.ilqr import solve_ilqr

    sc = load_scenario("furniture")
    game = solve_game(sc)
    a, b = BeliefSystem(sc, 1.0, 2.0).problem, BeliefSystem(sc, 0.5, 8.0).problem
    assert a._backward_eval is b._backward_eval and a._costs_eval is b._costs_eval
    system = BeliefSystem(sc, 1.0, 8.0)
    params = system.parameters(game.policy)
    for pr in (a, b):
        baked = pr.inlined()
        assert baked.constants.numel() == 0 and baked.fingerprint != pr.fingerprint
        z0 = system.z0()
        res, ref = (solve_ilqr(q, z0, params=params) for q in (pr, baked))
        assert res.converged and ref.converged and res.iterations == ref.iterations > 1
        assert close(res.X, ref.X, 1e-10) and abs(res.cost - ref.cost) <= 1e-10 * max(1.0, abs(ref.cost))
        g, gr = pr.feedback_nash(res.X, res.U, params), baked.feedback_nash(res.X, res.U, params)
        assert close(g.P, gr.P) and close(g.alpha, gr.alpha)
    assert not close(a.costs(res.X, res.U, params), b.costs(res.X, res.U, params), 1e-3)


# -- scenario constants (ScenarioBuilder.constant) ----------------------------------------------
def test_scenario_weights_are_constants_shared_by_the_game_and_the_demonstration():
    """Platooning at two guidance weights: one game structure and one demonstration structure,
    and each solve equals that of the scenario with the weights baked in."""
    from intentdemo import load_scenario
    from intentdemo.games.belief_system import BeliefSystem
    from intentdemo.games.equilibrium import GameOptions, game_problem, solve_game
    from intentdemo.solvers.ilqr import solve_ilqr

    scenarios = [load_scenario("platooning", {"guidance_weight": w}) for w in (5.0, 20.0)]
    assert [float(v) for v in scenarios[1].constant_values[:1]] == [20.0]
    games = [game_problem(sc) for sc in scenarios]
    assert games[0]._backward_eval is games[1]._backward_eval
    demos = [BeliefSystem(sc, 1.0, 0.5).problem for sc in scenarios]
    assert demos[0]._backward_eval is demos[1]._backward_eval
    options = GameOptions(initial_step=0.5, max_iterations=1000)
    for sc in scenarios:
        ref = sc.inlined()
        assert not ca.depends_on(ref.players[0].stage_cost, sc.constants)
        a, b = (solve_game(s, options=options) for s in (sc, ref))
        assert a.result.converged and a.result.iterations == b.result.iterations
        assert close(a.result.X, b.result.X, 1e-10) and close(a.policy.P, b.policy.P, 1e-9)
        systems = [BeliefSystem(s, 1.0, 0.5) for s in (sc, ref)]
        demo = [solve_ilqr(s.problem, s.z0(), params=s.parameters(a.policy)) for s in systems]
        assert demo[0].iterations == demo[1].iterations
        assert close(demo[0].X, demo[1].X, 1e-10) and close(demo[0].cost, demo[1].cost, 1e-10)
    costs = [solve_game(sc, options=options).result.cost for sc in scenarios]
    assert not close(costs[0], costs[1], 1e-3)            # the values reach the Functions


def test_a_run_after_a_run_with_other_constants_builds_nothing():
    """The second of two runs that differ only in a scenario weight and ρ2 spends no time building
    Functions (the sweep's build_time_s of every later point of a worker)."""
    from intentdemo.experiment.config import ExperimentConfig
    from intentdemo.experiment.pipeline import run_experiment
    first = run_experiment(ExperimentConfig(scenario="bimanual", rho2=1.0, plots=False,
                                            parameters={"goal_weight": 1.5}))
    second = run_experiment(ExperimentConfig(scenario="bimanual", rho2=4.0, plots=False,
                                             parameters={"goal_weight": 3.0}))
    assert second.timing["build_s"] == 0.0
    assert first.metrics["active"]["total_cost"] != second.metrics["active"]["total_cost"]


def drag_scenario(constant: bool):
    """A continuous-time scenario whose drag coefficient is a constant or a number."""
    from intentdemo.model.scenario import ScenarioBuilder
    sc = ScenarioBuilder("drag", dt=0.1, horizon=5)
    y, = sc.state("y")
    c = sc.constant("drag", 0.7) if constant else 0.7
    sc.intent("goal")
    a, = sc.player("a", "u")
    b, = sc.player("b", "u")
    sc.continuous_dynamics([a + b - c * ca.sin(y)], method="rk4", substeps=2)
    sc.cost("a", stage=y ** 2 + a ** 2)
    sc.cost("b", stage=y ** 2 + b ** 2)
    return sc.build(x0=[0.3], theta=[0.0])


def test_scenario_functions_at_the_values_and_with_constants():
    from intentdemo.io.errors import ScenarioError
    from intentdemo.model.scenario import ScenarioBuilder
    sc = ScenarioBuilder("toy", dt=0.1, horizon=5)
    x, = sc.state("x")
    th, = sc.intent("goal")
    w = sc.constant("weight", 3.0)
    k = sc.constant("gain", 0.5)
    a, = sc.player("a", "u")
    b, = sc.player("b", "u")
    sc.discrete_dynamics([x + k * (a + b)])
    sc.cost("a", stage=w * (x - th) ** 2 + a ** 2, terminal=w * x ** 2)
    sc.cost("b", stage=(x - th) ** 2 + b ** 2)
    sc.path_constraint("cap", w * x, upper=10.0)
    for name, value, message in (("weight", 1.0, "constant 'weight': the name is already declared"),
                                 ("x", 1.0, "constant 'x': the name is already declared"),
                                 ("w2", np.nan, "constant 'w2': the value must be a finite number"),
                                 ("w3", True, "constant 'w3': the value must be a finite number"),
                                 ("2w", 1.0, "a constant's name must be an identifier")):
        with pytest.raises(ScenarioError, match=message):
            sc.constant(name, value)
    scenario = sc.build(x0=[1.0], theta=[0.0])
    assert scenario.constant_values.tolist() == [3.0, 0.5]
    f, fk = scenario.dynamics_function(), scenario.dynamics_function(with_constants=True)
    assert float(f(2.0, [1.0, 1.0])) == 3.0 and float(fk(2.0, [1.0, 1.0], [3.0, 0.25])) == 2.5
    (c, cT), (ck, cTk) = scenario.cost_functions(), scenario.cost_functions(with_constants=True)
    assert np.asarray(c(2.0, [1.0, 0.0], 1.0)).ravel().tolist() == [4.0, 1.0]
    assert np.asarray(ck(2.0, [1.0, 0.0], 1.0, [1.0, 0.5])).ravel().tolist() == [2.0, 1.0]
    assert float(cT(2.0, 0.0)[0]) == 12.0 and float(cTk(2.0, 0.0, [2.0, 0.5])[0]) == 8.0
    (_, h, _, _), = scenario.path_constraints
    assert float(ca.Function("h", [scenario.x], [scenario.fix_constants(h)])(2.0)) == 6.0
    drag, numbers = drag_scenario(True), drag_scenario(False)     # a constant in a continuous rate
    assert ca.depends_on(drag.x_next, drag.constants) and numbers.constants.numel() == 0
    f1, f2 = drag.dynamics_function(), numbers.dynamics_function()
    assert abs(float(f1(0.3, [0.2, 0.1])) - float(f2(0.3, [0.2, 0.1]))) <= 1e-15
