"""The three-player unicycle benchmark game: its spec (dynamics, costs, horizon mapping, Euler
Jacobians), its cold-start solve, and that the tight solution is a local feedback Nash
equilibrium (a fixed point, and no player gains by re-optimising alone)."""

import numpy as np
import pytest

from intentdemo.benchmarks.baseline import UnicycleGameNumpy, lq_feedback_nash_numpy
from intentdemo import load_scenario
from intentdemo.model.scenario import scenario_module
from intentdemo.solvers.ilqgames import solve_ilqgames
from intentdemo.solvers.nash_check import unilateral_gains

@pytest.fixture(scope="module")
def game():
    mod = scenario_module("unicycle_benchmark")
    sc = load_scenario("unicycle_benchmark")
    exact, euler = mod.benchmark_problem(sc), mod.benchmark_problem(sc, euler=True)
    return mod, sc, exact, euler


def _near_miss_trajectory(rng, T=99):
    """Random states with the players close enough that proximity and speed bounds are active."""
    X = rng.normal(0, 0.4, (T + 1, 12))
    X[:, 3::4] = rng.uniform(-0.5, 2.5, (T + 1, 3))
    return X, rng.normal(0, 0.5, (T, 6))


def test_layout_and_horizon_mapping(game):
    mod, sc, exact, _ = game
    assert (sc.n, sc.control_sizes, sc.horizon, sc.dt) == (12, [2, 2, 2], 99, 0.1)
    X, U = _near_miss_trajectory(np.random.default_rng(0))
    # the spec's objective: plain sum over knots k = 0..99 of ℓ(k, x_k, u_k), u_99 = 0, the goal
    # only at k = 99, written out term by term here
    p = sc.parameters
    goals = np.asarray(p["goals"])
    J = np.zeros(3)
    for k in range(100):
        u = U[k] if k < 99 else np.zeros(6)
        for i in range(3):
            v, pos = X[k, 4 * i + 3], X[k, 4 * i:4 * i + 2]
            J[i] += 5 * (u[2 * i] ** 2 + u[2 * i + 1] ** 2) + 15 * v ** 2
            J[i] += 25 * (v + 0.05) ** 2 if v < -0.05 else 0
            J[i] += 25 * (v - 2) ** 2 if v > 2 else 0
            for j in range(3):
                d = np.linalg.norm(pos - X[k, 4 * j:4 * j + 2])
                J[i] += 25 * (1.2 - d) ** 2 if j != i and d < 1.2 else 0
            J[i] += 150 * np.sum((pos - goals[i]) ** 2) if k * 0.1 >= 10 - 0.15 else 0
    assert np.allclose(exact.costs(X, U, exact.zero_parameters()), J, rtol=1e-12)


def test_dynamics_are_rk4_with_two_substeps(game):
    _, sc, exact, _ = game
    ref = UnicycleGameNumpy(sc.parameters)
    rng = np.random.default_rng(1)
    for _ in range(5):
        x, u = rng.normal(size=12), rng.normal(size=6)
        assert np.allclose(np.asarray(exact.dynamics(x, u, [])).ravel(), ref.step(x, u), atol=1e-14)
    # an RK4 step of 0.05 s is accurate to O(h⁵): compare with a fine Euler integration
    x, u = rng.normal(size=12), rng.normal(size=6)
    y = x.copy()
    for _ in range(20000):
        y = y + 0.1 / 20000 * ref.rate(y, u)
    assert np.allclose(np.asarray(exact.dynamics(x, u, [])).ravel(), y, atol=1e-4)


def test_exact_jacobians_match_finite_differences_and_euler_option_matches_spec(game):
    _, sc, exact, euler = game
    X, U = _near_miss_trajectory(np.random.default_rng(2))
    Pm = exact.zero_parameters()
    lq = exact.lq_approximation(X, U, Pm)
    f = lambda x, u: np.asarray(exact.dynamics(x, u, [])).ravel()  # noqa: E731
    t, h = 17, 1e-6
    A_fd = np.column_stack([(f(X[t] + h * e, U[t]) - f(X[t] - h * e, U[t])) / (2 * h) for e in np.eye(12)])
    B_fd = np.column_stack([(f(X[t], U[t] + h * e) - f(X[t], U[t] - h * e)) / (2 * h) for e in np.eye(6)])
    assert np.allclose(lq["A"][t], A_fd, atol=1e-8) and np.allclose(lq["B"][t], B_fd, atol=1e-8)
    # the Euler option: the spec's A = I + ΔT ∂f/∂x, B = ΔT ∂f/∂u and the same cost derivatives
    ref = UnicycleGameNumpy(sc.parameters)
    lq_e = euler.lq_approximation(X, U, Pm)
    A, B = ref.euler_jacobians(X)
    q = ref.quadratize(X, U)
    assert np.allclose(lq_e["A"], A, atol=1e-14) and np.allclose(lq_e["B"], B, atol=1e-14)
    for k in "QlRrS":
        assert np.allclose(lq_e[k], q[k], atol=1e-10), k
    assert np.abs(q["Q"][:, :, 0, 4]).max() > 0  # proximity coupling was active somewhere


def test_one_euler_iteration_matches_numpy_reference(game):
    """One iteration of the spec's algorithm from the zero-control rollout: same gains."""
    _, sc, exact, euler = game
    ref = UnicycleGameNumpy(sc.parameters)
    T = sc.horizon
    X, U = ref.rollout(sc.x0, np.zeros((T + 1, 12)), np.zeros((T, 6)), np.zeros((T, 6, 12)),
                       np.zeros((T, 6)))
    gains = euler.feedback_nash(X, U, euler.zero_parameters(), 5.0, 5.0)
    A, B = ref.euler_jacobians(X)
    Pn, an = lq_feedback_nash_numpy(dict(A=A, B=B, **ref.quadratize(X, U, (5.0, 5.0))), [2, 2, 2])
    assert np.allclose(gains.P, Pn, atol=1e-10) and np.allclose(gains.alpha, an, atol=1e-10)


def test_cold_start_converges_and_tight_solution_is_local_nash(game):
    mod, sc, exact, _ = game
    loose = solve_ilqgames(exact, sc.x0, options=mod.benchmark_options())
    assert loose.converged and 5 <= loose.iterations <= 30
    assert loose.history[0]["step"] == 0.375  # the first 0.75 step leaves the trust region
    tight = solve_ilqgames(exact, sc.x0,
                           options=mod.benchmark_options(tolerance=1e-6, max_iterations=200))
    assert tight.converged
    # a fixed point: the LQ game about the solution has (almost) no feed-forward left
    alpha = exact.feedback_nash(tight.X, tight.U, exact.zero_parameters(), 5.0, 5.0).alpha
    assert np.max(np.abs(alpha)) < 1e-5
    # no player gains by re-optimising against the others' feedback laws
    gains = unilateral_gains(mod.benchmark_problem(sc), tight.policy, sc.x0)
    assert all(g.converged and abs(g.relative_gain) < 1e-6 for g in gains), gains
    # ... whereas the benchmark's 0.1 stopping point is not an equilibrium (spec §7)
    gains = unilateral_gains(mod.benchmark_problem(sc), loose.policy, sc.x0)
    assert max(g.relative_gain for g in gains) > 1e-4


def test_euler_fixed_point_matches_numpy_reference(game):
    """The spec's algorithm in numpy and the toolbox with the Euler option reach the same tight
    fixed point (the loose 0.1 stopping point is path-sensitive, spec §8)."""
    mod, sc, exact, euler = game
    ref = UnicycleGameNumpy(sc.parameters)
    _, _, costs_np, its, ok = ref.solve(sc.x0, tolerance=1e-6)
    res = solve_ilqgames(exact, sc.x0, linearization=euler,
                         options=mod.benchmark_options(tolerance=1e-6, max_iterations=200))
    assert ok and res.converged
    assert np.allclose(res.cost, costs_np, rtol=1e-7)
