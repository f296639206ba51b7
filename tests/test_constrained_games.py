"""Hard constraints in games and in one player's problem (issue 23, the solver layer): the
augmented-Lagrangian solvers against independent references — the stacked KKT conditions of an
LQ game with equalities solved in numpy, Ipopt best responses, an Ipopt optimum — bad
declarations, infeasible and NaN constraints, compiled == default bit for bit, and no
constraint == today's results bit for bit. The games are in constrained_games.py."""

import dataclasses
import logging
import time

import casadi as ca
import numpy as np
import pytest

from intentdemo import load_scenario
from intentdemo.benchmarks.constrained_intersection import OPTIONS, intersection
from intentdemo.io.errors import SolverError
from intentdemo.games.equilibrium import game_problem
from intentdemo.solvers.augmented_lagrangian import (ConstrainedGameOptions,
                                                     ConstrainedILQROptions,
                                                     solve_constrained_ilqgames,
                                                     solve_constrained_ilqr)
from intentdemo.solvers.constraints import Constraint
from intentdemo.solvers.ilqgames import solve_ilqgames
from intentdemo.solvers.ilqr import solve_ilqr
from intentdemo.solvers.nash_check import constrained_gains, unilateral_gains
from intentdemo.solvers.problem import build_seconds

from constrained_games import (ipopt_best_response, ipopt_optimum, obstacle, point_masses,
                               rendezvous, rendezvous_equilibrium, rendezvous_gains)


def min_distance(X, players=2):
    p = [X[:, 4 * i:4 * i + 2] for i in range(players)]
    return min(np.min(np.linalg.norm(p[i] - p[j], axis=1)) for i in range(players)
               for j in range(i + 1, players))


def local_check(problem, res, x0):
    """The constrained best responses started at each player's own multipliers and penalties."""
    return constrained_gains(problem, res.policy, x0, multipliers=res.multipliers,
                             penalties=res.penalties)


# -- declarations ----------------------------------------------------------------------------------
@pytest.mark.parametrize("change, message", [
    (dict(g=ca.SX.sym("r", 1, 2)), "must be a non-empty SX column"),
    (dict(players=(5,)), "players must be distinct indices 0..1"),
    (dict(g=ca.SX.sym("stranger")), "not a state, control, parameter or constant"),
    (dict(when="always"), "when must be one of"),
    (dict(when="terminal", g=ca.SX.sym("u", 4)[0]), "not a state, control"),
])
def test_a_bad_declaration_names_the_problem_and_the_constraint(change, message):
    problem, _ = point_masses()
    bad = dataclasses.replace(problem.constraints[0], **change)
    with pytest.raises(ValueError, match=message) as info:
        dataclasses.replace(problem, constraints=(bad,))
    assert "point_masses: constraint 'distance 1-2'" in str(info.value)


def test_a_terminal_constraint_on_controls_and_a_repeated_name_are_refused():
    problem, _ = point_masses()
    on_u = Constraint("push", problem.u[0] - 1.0, when="both")
    with pytest.raises(ValueError, match="'push': holds at the end .* depends on controls"):
        dataclasses.replace(problem, constraints=(on_u,))
    with pytest.raises(ValueError, match="names must be distinct"):
        dataclasses.replace(problem, constraints=problem.constraints * 2)


def test_the_unconstrained_solvers_refuse_a_constrained_problem():
    problem, x0 = point_masses()
    with pytest.raises(SolverError, match="ignores constraints.*'distance 1-2'.*"
                                          "solve_constrained_ilqgames"):
        solve_ilqgames(problem, x0)
    one, z0 = obstacle()
    with pytest.raises(SolverError, match="'obstacle', 'stop'.*solve_constrained_ilqr"):
        solve_ilqr(one, z0)


# -- no constraint: today's results ----------------------------------------------------------------
def test_without_constraints_the_results_are_todays_bit_for_bit():
    """A shipped game (lunar lander) and a point-mass game without constraints: the constrained
    solvers return exactly the unconstrained solvers' results; declaring none leaves the
    fingerprint (so the shared and compiled maps) as it was."""
    sc = load_scenario("lunar_lander")
    lander, x0 = game_problem(sc), np.concatenate([sc.x0, sc.theta_true])
    free, p0 = point_masses()
    free = dataclasses.replace(free, constraints=())
    for problem, start in ((lander, x0), (free, p0)):
        today, now = solve_ilqgames(problem, start), solve_constrained_ilqgames(problem, start)
        for a, b in ((today.X, now.X), (today.U, now.U), (today.policy.P, now.policy.P),
                     (today.cost, now.cost)):
            np.testing.assert_array_equal(a, b)
        assert now.reason == today.reason and now.constraints == [] and now.feasible
    one, z0 = obstacle()
    one = dataclasses.replace(one, constraints=())
    today, now = solve_ilqr(one, z0), solve_constrained_ilqr(one, z0)
    np.testing.assert_array_equal(today.U, now.U)
    np.testing.assert_array_equal(today.policy.P, now.policy.P)
    assert today.cost == now.cost
    rebuilt = dataclasses.replace(free, name=free.name)
    assert rebuilt.fingerprint == free.fingerprint
    assert point_masses()[0].fingerprint != free.fingerprint


# -- an LQ game with linear equalities: the stacked KKT conditions ---------------------------------
def test_the_lq_equality_game_is_the_stacked_kkt_solution():
    """The rendezvous game (shared terminal equality, player 1's private stage equality): the
    AL fixed point equals the numpy solution of every player's KKT conditions stacked with its
    multipliers (the shared constraint's equal for both: the variational equilibrium), with
    the feedback gains of the augmented LQ game at the result's final penalties. Two penalty
    schedules end at different penalties and so at different equilibria (the gains, and with
    them the nominal, depend on μ's curvature), each its own reference's."""
    problem, x0 = rendezvous()
    ends = []
    for mu0 in (1.0, 100.0):
        res = solve_constrained_ilqgames(problem, x0, options=ConstrainedGameOptions(
            constraint_tolerance=1e-10, initial_penalty=mu0))
        assert res.converged and res.max_violation < 1e-10, res.reason
        P = rendezvous_gains(problem.horizon, res.penalties)
        np.testing.assert_allclose(res.policy.P, P, atol=1e-9, rtol=0)
        U, lam_heading, lam_meet = rendezvous_equilibrium(x0, P)
        np.testing.assert_allclose(res.U, U, atol=1e-8, rtol=0)
        np.testing.assert_allclose(res.multipliers["heading"][0]["stage"][:, 0], lam_heading,
                                   atol=1e-7, rtol=0)
        for player in (0, 1):
            np.testing.assert_allclose(res.multipliers["rendezvous"][player]["terminal"],
                                       lam_meet, atol=1e-7, rtol=0)
        check = local_check(problem, res, x0)
        assert all(abs(g.relative_gain) < 1e-8 and g.feasible for g in check.gains)
        assert [c.active_steps for c in check.constraints] == [[problem.horizon],
                                                               list(range(problem.horizon))]
        ends.append(res)
    assert ends[0].penalties != ends[1].penalties
    assert np.max(np.abs(ends[0].U - ends[1].U)) > 1e-6


def test_the_equilibrium_is_the_penalty_s_and_converges_like_one_over_mu():
    """What a run reports is the AL feedback equilibrium at its final penalties (recorded): at a
    fixed μ (initial_penalty = penalty_max = μ) each is the stacked KKT solution with the gains
    of the augmented LQ game at μ, and as μ grows the nominal converges to the μ → ∞ limit,
    like 1/μ once μ is large: successive decades from 10 to 10⁶ differ by 0.65, 0.66, 0.44,
    0.11 and 0.013 (max |ΔU|), the last two a factor 8.6 apart."""
    problem, x0 = rendezvous()
    U = {}
    for mu in (1e4, 1e5, 1e6):
        res = solve_constrained_ilqgames(problem, x0, options=ConstrainedGameOptions(
            constraint_tolerance=1e-10, initial_penalty=mu, penalty_max=mu))
        assert res.converged and set(res.penalties["rendezvous"].values()) == {mu}, res.reason
        P = rendezvous_gains(problem.horizon, res.penalties)
        np.testing.assert_allclose(res.U, rendezvous_equilibrium(x0, P)[0], atol=1e-11 * mu,
                                   rtol=0)         # (the systems are conditioned like μ)
        U[mu] = res.U
    near, far = (float(np.max(np.abs(U[a] - U[10 * a]))) for a in (1e5, 1e4))
    assert 0.05 < far < 0.2 and 5.0 < far / near < 15.0


# -- collision avoidance ---------------------------------------------------------------------------
def test_a_collision_the_unconstrained_equilibrium_allows_is_prevented():
    """Point masses crossing paths: the unconstrained equilibrium passes within 0.2 of each
    other; the constrained one keeps 0.5 to 1e-4 (in g = d² − ‖Δp‖²) and the private actuator
    limits |a| ≤ 1, and no player's constrained best response — ours from its multipliers,
    Ipopt's from the equilibrium — improves its cost by 1e-3 relative."""
    problem, x0 = point_masses(u_max=1.0)
    free = solve_ilqgames(dataclasses.replace(problem, constraints=()), x0)
    assert min_distance(free.X) < 0.2 and np.max(np.abs(free.U)) > 1.5
    res = solve_constrained_ilqgames(problem, x0)
    assert res.converged and res.status == "converged" and res.max_violation <= 1e-4, res.reason
    assert min_distance(res.X) ** 2 >= 0.25 - 1e-4 and np.max(np.abs(res.U)) <= 1.0 + 1e-4
    assert {c.name: bool(c.active_steps) for c in res.constraints} == {
        "distance 1-2": True, "actuator 1": True, "actuator 2": True}
    check = local_check(problem, res, x0)
    assert all(g.relative_gain < 1e-3 and g.feasible and g.converged for g in check.gains)
    assert check.max_violation <= 1e-4
    for i in range(2):
        ipopt = ipopt_best_response(problem, res.policy, x0, i)
        assert (res.cost[i] - ipopt) / res.cost[i] < 1e-3


def test_a_policy_that_is_no_constrained_equilibrium_is_found_out():
    """The equilibrium of the game with a 0.8 minimum distance is feasible for the 0.5 game but
    not its equilibrium: both players gain > 1e-3 by coming closer, by our check and Ipopt's."""
    problem, x0 = point_masses(u_max=1.0)
    wide = solve_constrained_ilqgames(point_masses(u_max=1.0, min_distance=0.8)[0], x0)
    assert wide.converged
    check = constrained_gains(problem, wide.policy, x0)
    assert check.max_violation <= 1e-4              # (the actuator limits, active)
    for i, g in enumerate(check.gains):
        assert g.relative_gain > 1e-2 and g.feasible
        ipopt = ipopt_best_response(problem, wide.policy, x0, i)
        assert (wide.cost[i] - ipopt) / wide.cost[i] > 1e-2
        assert abs((g.best_response_cost - ipopt) / ipopt) < 1e-3


def test_three_players_with_shared_distances_and_private_limits():
    problem, x0 = point_masses(n_players=3, u_max=1.0)
    res = solve_constrained_ilqgames(problem, x0)
    assert res.converged and res.max_violation <= 1e-4, res.reason
    assert min_distance(res.X, 3) ** 2 >= 0.25 - 1e-4
    assert len(res.multipliers["distance 1-3"]) == 3 and len(res.multipliers["actuator 2"]) == 1
    shared = res.multipliers["distance 1-2"]
    np.testing.assert_array_equal(shared[0]["stage"], shared[2]["stage"])   # variational
    assert all(g.relative_gain < 1e-3 for g in local_check(problem, res, x0).gains)


# -- bad input -------------------------------------------------------------------------------------
def test_an_infeasible_constraint_is_reported_not_a_crash():
    """Contradictory private limits (a1x ≥ 1 and a1x ≤ −1), and a state limit that x₀ violates
    (p1x ≥ 0 at t = 0, px = −2): results marked infeasible naming the constraint and step."""
    problem, x0 = point_masses()
    a1x, p1x = problem.u[0], problem.x[0]
    both = (Constraint("push", 1.0 - a1x, players=(0,)), Constraint("pull", a1x + 1.0, players=(0,)))
    res = solve_constrained_ilqgames(dataclasses.replace(problem, constraints=both), x0)
    assert not res.converged and res.status == "infeasible" and not res.feasible
    assert res.max_violation > 0.5
    assert "no iterate was ever feasible" in res.reason
    assert "'push' violated" in res.reason or "'pull' violated" in res.reason
    assert "step t = " in res.reason
    start = (Constraint("right half", -p1x, players=(0,)),)
    res = solve_constrained_ilqgames(dataclasses.replace(problem, constraints=start), x0)
    assert res.status == "infeasible" and "'right half' violated by 2.000e+00 at step t = 0" \
        in res.reason
    assert res.constraints[0].max_violation == pytest.approx(2.0)


def test_nan_in_g_is_a_solver_error_naming_the_constraint_and_step():
    problem, x0 = point_masses()
    root = Constraint("root", ca.sqrt(problem.x[0] + 1.0) - 10.0, when="both")
    with pytest.raises(SolverError, match=r"point_masses: the initial rollout: constraint 'root' "
                                          r"is nan at step t = 0 \(component 0\)"):
        solve_constrained_ilqgames(dataclasses.replace(problem, constraints=(root,)), x0)
    with pytest.raises(SolverError, match="unilateral_gains ignores constraints"):
        unilateral_gains(problem, solve_constrained_ilqgames(problem, x0).policy, x0)


# -- compiled, constants, the iteration table ------------------------------------------------------
def test_compiled_equals_default_bit_for_bit():
    problem, x0 = point_masses(u_max=1.0)
    default = solve_constrained_ilqgames(problem, x0)
    compiled = solve_constrained_ilqgames(dataclasses.replace(problem, jit=True), x0)
    for a, b in ((default.X, compiled.X), (default.U, compiled.U),
                 (default.policy.P, compiled.policy.P), (default.cost, compiled.cost)):
        np.testing.assert_array_equal(a, b)
    for name, players in default.multipliers.items():
        for i, lam in players.items():
            for where, values in lam.items():
                np.testing.assert_array_equal(values, compiled.multipliers[name][i][where])
    assert default.history == compiled.history and default.reason == compiled.reason


def test_multipliers_and_penalties_are_inputs_so_the_maps_are_built_once():
    """Weights as constants κ: the same equilibrium as with the numbers inlined; after the
    first solve, a solve at other weights (and all its outer iterations) builds no map."""
    problem, x0 = point_masses(u_max=1.0, constants=True, name="point_masses_kappa")
    res = solve_constrained_ilqgames(problem, x0)
    inlined = solve_constrained_ilqgames(problem.inlined(), x0)
    np.testing.assert_allclose(res.U, inlined.U, atol=1e-10, rtol=0)
    assert res.outer_iterations > 2
    before = build_seconds()
    other = solve_constrained_ilqgames(problem.with_constant_values([1.3, 0.1]), x0)
    assert other.converged and build_seconds() == before
    assert not np.allclose(other.U, res.U)


def test_the_iteration_table_shows_violation_and_penalty(caplog):
    problem, x0 = point_masses(u_max=1.0)
    with caplog.at_level(logging.DEBUG, logger="intentdemo.augmented_lagrangian"):
        res = solve_constrained_ilqgames(problem, x0)
    lines = [r.getMessage() for r in caplog.records if r.name == "intentdemo.augmented_lagrangian"]
    assert lines[0] == "AL iLQGames point_masses"
    assert lines[1].split() == ["outer", "inner", "violation", "worst", "penalty", "J1", "J2"]
    assert len([ln for ln in lines if ln.split()[0].isdigit()]) == res.outer_iterations
    assert lines[-1].startswith("AL iLQGames point_masses: converged at outer iteration")


# -- one player (the demonstration's AL) -----------------------------------------------------------
def test_the_single_player_al_ilqr_reaches_ipopts_constrained_optimum():
    """A point mass around a disc, stopping at the goal, |u| ≤ 1 by box iLQR: the AL iLQR's
    cost equals Ipopt's optimum of the same problem to 1e-7 relative, constraints to 1e-8."""
    problem, x0 = obstacle()
    res = solve_constrained_ilqr(problem, x0, lower=-1.0, upper=1.0,
                                 options=ConstrainedILQROptions(constraint_tolerance=1e-8))
    assert res.converged and res.max_violation <= 1e-8, res.reason
    assert np.max(np.abs(res.U)) <= 1.0 and np.max(np.abs(res.X[-1, 2:])) <= 1e-8
    assert abs(res.cost - ipopt_optimum(problem, x0, -1.0, 1.0)) / res.cost < 1e-7
    assert res.multipliers["obstacle"][0]["stage"].max() > 0        # the disc is touched


# -- the three-car intersection (C++ three_player_intersection size) -------------------------------
def test_three_car_intersection():
    """n = 14 + θ (two bicycles and a pedestrian), m = 6, T = 40: the unconstrained equilibrium
    drives the cars into each other; the constrained one converges with every constraint met to
    1e-4 and each player's local constrained best response gaining < 1e-3 (cold solve time,
    iterations and violation in the benchmark suite's row)."""
    problem, x0 = intersection()
    free = solve_ilqgames(dataclasses.replace(problem, constraints=()), x0)
    p1, p2 = free.X[:, 0:2], free.X[:, 5:7]
    assert np.min(np.linalg.norm(p1 - p2, axis=1)) < 1.0
    t0 = time.perf_counter()
    res = solve_constrained_ilqgames(problem, x0, options=ConstrainedGameOptions(
        **OPTIONS))
    elapsed = time.perf_counter() - t0
    assert res.converged and res.max_violation <= 1e-4, res.reason
    assert np.min(np.linalg.norm(res.X[:, 0:2] - res.X[:, 5:7], axis=1)) >= 2.0 - 1e-4
    check = local_check(problem, res, x0)
    assert all(g.relative_gain < 1e-3 and g.feasible for g in check.gains), check.gains
    print(f"intersection: {elapsed * 1e3:.0f} ms (default), {res.outer_iterations} outer / "
          f"{res.iterations} inner iterations, violation {res.max_violation:.1e}, gains "
          + "/".join(f"{g.relative_gain:.1e}" for g in check.gains))
