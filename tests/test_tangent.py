"""The fixed-point tangent (intentdemo/solvers/lq/tangent.py, ``theta_gain: implicit``): the θ-gain
of its sweeps equals central differences of re-solves and the GMRES solve of the same linear
system on games of every shape (two and three players, one and two intents, with and without
regularisation, SX and MX steps), its other columns are the derivative in x₀ too, and the
compiled sweep equals the interpreted one bit for bit."""

import dataclasses

import casadi as ca
import numpy as np
import pytest

from intentdemo import GaussianBelief, ScenarioBuilder, load_scenario
from intentdemo.games.equilibrium import GameOptions, game_problem, solve_game
from intentdemo.model.scenario import scenario_module
from intentdemo.solvers.ilqgames import solve_ilqgames
from intentdemo.solvers.problem import SX_TANGENT_SIZE
from intentdemo.io.errors import SolverError
from intentdemo.solvers.compiled import Evaluator
from intentdemo.solvers.lq.tangent import (Tangent, TangentSweep, check_tangent, tangent_forward,
                                           tangent_step, tangent_terminal)

TIGHT = dict(tolerance=1e-12, max_iterations=2000)


def three_players_two_intents():
    """Three planar point masses with cubic drag, d = 2 (player 1's goal), costs coupled through
    a soft collision term and player 3 tracking the midpoint of the others: no shipped scenario."""
    sc = ScenarioBuilder("three_two", dt=0.1, horizon=15)
    p = sc.state("x1 y1 x2 y2 x3 y3")
    gx, gy = sc.intent("gx gy")
    u = [sc.player("one", "ax ay")]
    u += [sc.player(name, "ax ay", estimator=GaussianBelief([0.0, 0.0], np.eye(2)))
          for name in ("two", "three")]
    pos = [ca.vertcat(*p[2 * i:2 * i + 2]) for i in range(3)]
    acc = [ca.vertcat(*ui) for ui in u]
    sc.discrete_dynamics([pos[i][k] + 0.1 * acc[i][k] - 0.05 * pos[i][k] ** 3
                          for i in range(3) for k in range(2)])
    goal = ca.vertcat(gx, gy)
    near = ca.exp(-ca.sumsqr(pos[0] - pos[1]))
    sc.cost("one", stage=ca.sumsqr(pos[0] - goal) + ca.sumsqr(acc[0]) + near,
            terminal=2 * ca.sumsqr(pos[0] - goal))
    sc.cost("two", stage=ca.sumsqr(pos[1] - pos[0]) + ca.sumsqr(acc[1]) + 0.5 * near
            + 0.1 * ca.sumsqr(pos[1] - goal) ** 2)
    sc.cost("three", stage=ca.sumsqr(pos[2] - 0.5 * (pos[0] + pos[1])) + ca.sumsqr(acc[2])
            + 0.2 * gx * pos[2][0])
    return sc.build(x0=[1.0, 0.5, -0.5, 1.0, 0.3, -0.8], theta=[0.8, -0.4])


def state_dependent_control_costs():
    """Three players, d = 1, whose control Hessians Rᵢ and cross terms Sᵢ depend on x and u
    (the batched MX step's δR, δS terms; no shipped scenario has them)."""
    sc = ScenarioBuilder("control_costs", dt=0.1, horizon=12)
    p = sc.state("p1 p2 p3 v")
    g, = sc.intent("g")
    u = [sc.player("one", "a b")] + [sc.player(name, "a", estimator=GaussianBelief([0.0], 1.0))
                                     for name in ("two", "three")]
    (a1, b1), (a2,), (a3,) = u
    sc.discrete_dynamics([p[0] + 0.1 * p[3] + 0.1 * a1, p[1] + 0.1 * ca.sin(p[0]) + 0.1 * a2,
                          p[2] + 0.1 * a3 * (1 + 0.1 * p[1]), p[3] + 0.1 * b1 - 0.02 * p[3] ** 3])
    sc.cost("one", stage=(p[0] - g) ** 2 + (1 + 0.2 * p[1] ** 2) * a1 ** 2 + b1 ** 2
            + 0.3 * p[2] * a1 * b1 + 0.05 * a1 ** 3 * p[0], terminal=2 * (p[0] - g) ** 2)
    sc.cost("two", stage=(p[1] - p[0]) ** 2 + (1 + 0.1 * ca.cos(p[2])) * a2 ** 2
            + 0.2 * p[3] * a2 * a1)
    sc.cost("three", stage=(p[2] - 0.5 * p[1]) ** 2 + a3 ** 2 + 0.1 * p[0] * p[2] * a3
            + 0.1 * g * p[2])
    return sc.build(x0=[0.5, -0.3, 0.2, 0.4], theta=[0.7])


def unicycle():
    """The three-player unicycle benchmark game (d = 2: player 1's goal) over 40 steps, with its
    regularisation ε = (5, 5) and trust region."""
    sc = load_scenario("unicycle_benchmark")
    options = scenario_module("unicycle_benchmark").benchmark_options().__dict__
    return sc, GameOptions(**{**options, **TIGHT}), game_problem(sc, horizon=40)


def rel(a, b):
    return np.max(np.abs(a - b)) / np.max(np.abs(b))


CASES = {
    "furniture": lambda: (load_scenario("furniture"), GameOptions(**TIGHT), None),
    "platooning": lambda: (load_scenario("platooning"), GameOptions(initial_step=0.5, **TIGHT), None),
    "unicycle": unicycle,
    "three_two": lambda: (three_players_two_intents(), GameOptions(**TIGHT), None),
}


@pytest.mark.parametrize("information", ["feedback", "open_loop"])
@pytest.mark.parametrize("case", CASES)
def test_sweep_gain_equals_fd_and_gmres(case, information):
    """For the feedback and the open-loop fixed point alike (each differentiated through its own
    recursion; platooning's OLNE does not depend on θ: every method gives exactly zero)."""
    sc, opt, pr = CASES[case]()
    pr, opt.information = pr or game_problem(sc), information
    sol = {m: solve_game(sc, options=opt, problem=pr, theta_gain_method=m)
           for m in ("implicit", "implicit_gmres", "fd")}
    assert all(s.result.converged and s.result.information == information for s in sol.values())
    K = {m: s.gain.K for m, s in sol.items()}
    d = sc.theta_true.size
    assert K["implicit"].shape == (pr.horizon, pr.m, d)
    assert sol["implicit"].gain.residual < 1e-9 and sol["implicit"].gain.products == 0
    lq = -sol["implicit"].result.policy.P[:, :, sc.n:]
    if case == "platooning" and information == "open_loop":
        assert all(np.all(k == 0) for k in (*K.values(), lq))
        return
    assert rel(K["implicit"], K["fd"]) < 1e-6
    assert rel(K["implicit"], K["implicit_gmres"]) < 1e-6
    assert rel(lq, K["fd"]) > 1e-3                   # the LQ step's −P_θ differs


@pytest.mark.parametrize("information", ["feedback", "open_loop"])
def test_the_sweep_is_the_derivative_in_every_direction_of_x0(information):
    """Column k of ∂Ū/∂x̃₀ is the central difference of re-solves from x̃₀ ± h e_k, for a
    physical state as for θ (furniture)."""
    sc = load_scenario("furniture")
    pr, opt = game_problem(sc), GameOptions(**TIGHT)
    x0 = np.concatenate([sc.x0, sc.theta_true])
    res = solve_ilqgames(pr, x0, options=opt, information=information)
    tangent = pr.fixed_point_tangent(res.X, res.U, pr.zero_parameters(), information=information)
    h = 1e-5
    for k in range(pr.n):
        ends = [solve_ilqgames(pr, x0 + s * h * np.eye(pr.n)[k], init=res.U, options=opt,
                               information=information) for s in (1, -1)]
        dU, dX = ((a - b) / (2 * h) for a, b in ((ends[0].U, ends[1].U), (ends[0].X, ends[1].X)))
        assert rel(tangent.dU[:, :, k], dU) < 1e-6 and rel(tangent.dX[:, :, k], dX) < 1e-6


def _sweep(pr, kind):
    (Z, zeta, _, _), eps, lq_data, term = pr._backward_data()
    step = tangent_step(pr.name, pr.x, pr.u, pr.p, pr.constants, eps, (Z, zeta), lq_data,
                        pr.control_sizes, kind)
    parts = (step, tangent_terminal(pr.name, pr.x, pr.constants, eps, term),
             tangent_forward(pr.name, step, pr.horizon, pr.n, pr.m))
    return TangentSweep(*map(Evaluator, parts), pr.horizon, pr.n, pr.m, pr.n_p,
                        pr.constants.numel(), pr.n_costs)


@pytest.mark.parametrize("make", [three_players_two_intents, state_dependent_control_costs])
def test_sx_and_mx_steps_agree_and_the_size_rule(make):
    """The step by SX's forward derivatives and the batched MX step (every term of it: the
    second game's Rᵢ and Sᵢ depend on x and u) give one sweep to round-off."""
    sc = make()
    pr = game_problem(sc)
    if make is three_players_two_intents:
        assert pr.n_costs * pr.n ** 4 > SX_TANGENT_SIZE                   # its sweep is MX
        assert 2 * game_problem(load_scenario("furniture")).n ** 4 <= SX_TANGENT_SIZE
    res = solve_game(sc, options=GameOptions(**TIGHT), problem=pr).result
    outs = []
    for kind in (ca.SX, ca.MX):
        out = _sweep(pr, kind)(res.X, res.U, pr.zero_parameters(), pr.constant_values,
                               np.array([0.1, 0.2]))
        outs.append([out.dX, out.dU, out.alpha])
    for a, b in zip(*outs):
        assert np.max(np.abs(a - b)) <= 1e-11 * max(1.0, np.max(np.abs(b)))


@pytest.mark.parametrize("information", ["feedback", "open_loop"])
@pytest.mark.parametrize("name", ["furniture", "three_two"])
def test_compiled_sweep_equals_interpreted(name, information):
    """furniture's SX step and the three-player game's MX step, compiled: bit for bit."""
    sc = load_scenario(name) if name == "furniture" else three_players_two_intents()
    plain = game_problem(sc, jit=False)
    res = solve_game(sc, options=GameOptions(**TIGHT, information=information),
                     problem=plain).result
    a, b = (pr.fixed_point_tangent(res.X, res.U, pr.zero_parameters(), 0.1, 0.0, information)
            for pr in (plain, dataclasses.replace(plain, jit=True)))
    for field in ("dX", "dU", "alpha"):
        assert np.array_equal(getattr(a, field), getattr(b, field)), field


def test_a_singular_step_is_named():
    """A singular step system at t makes the sweep non-finite at every step ≤ t: the error
    names t (and sensitivity's adds the fallback)."""
    T, n, m = 6, 3, 2
    tangent = Tangent(np.zeros((T + 1, n, n)), np.zeros((T, m, n)), np.zeros((T, m)))
    check_tangent(tangent)
    tangent.dU[:4] = np.nan
    with pytest.raises(SolverError, match="non-finite values at step t = 3"):
        check_tangent(tangent, "game: ")
