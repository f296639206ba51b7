"""The fast paths give the default's results: in-place calls, the fused LQ step, compiled C."""

import dataclasses
import json
import shutil

import casadi as ca
import numpy as np
import pytest

from intentdemo.benchmarks.baseline import DMStepCalls, lq_feedback_nash_numpy, regularize
from intentdemo.benchmarks.suite import main, measure, point_mass_lq
from intentdemo import SolverError, load_scenario
from intentdemo.model.scenario import scenario_module
from intentdemo.io import build_cache
from intentdemo.solvers import compiled
from intentdemo.solvers.compiled import compile_function
from intentdemo.solvers.ilqgames import solve_ilqgames
from intentdemo.solvers.lq.kernels import open_loop_propagate_kernel, propagate_kernel
from intentdemo.solvers.lq.open_loop import open_loop_propagate
from intentdemo.solvers.problem import ILQProblem, structured_symbol
from intentdemo.solvers.lq.riccati import lq_feedback_nash, propagate

needs_cc = pytest.mark.skipif(shutil.which("gcc") is None, reason="no C compiler")


def random_lq(rng, T=30, sizes=(2, 1), n=5):
    N, m = len(sizes), sum(sizes)
    sym = lambda M: M + np.swapaxes(M, -1, -2)  # noqa: E731
    return dict(A=np.eye(n) + 0.2 * rng.normal(size=(T, n, n)), B=0.3 * rng.normal(size=(T, n, m)),
                Q=sym(0.1 * rng.normal(size=(T + 1, N, n, n))) + 2 * np.eye(n),
                l=rng.normal(size=(T + 1, N, n)),
                R=sym(0.1 * rng.normal(size=(T, N, m, m))) + 2 * np.eye(m),
                r=rng.normal(size=(T, N, m)), S=0.1 * rng.normal(size=(T, N, m, n))), list(sizes)


def cross_term_problem(jit=False):
    """A 2-player nonlinear problem with x–u cross terms and per-step parameters p_t."""
    x, u, p = ca.SX.sym("x", 3), ca.SX.sym("u", 3), ca.SX.sym("p", 2)
    x_next = ca.vertcat(x[0] + 0.1 * ca.sin(x[1]) + 0.1 * u[0], x[1] + 0.1 * x[2] * u[1],
                        x[2] + 0.1 * u[2] + p[0])
    c1 = ca.sumsqr(x - p[1]) + ca.sumsqr(u[:2]) + x[0] * u[0] + 0.1 * x[1] ** 2 * u[2]
    c2 = (x[2] - 1) ** 2 + 2 * u[2] ** 2 + x[1] * u[2] + 0.3 * u[0] * u[2]
    return ILQProblem(x, u, p, x_next, [c1, c2], [ca.sumsqr(x), x[2] ** 4], [2, 1], 25,
                      name="cross", jit=jit)


def test_riccati_matches_numpy_reference():
    lq, sizes = random_lq(np.random.default_rng(0))
    sol = lq_feedback_nash(lq, sizes)
    P, alpha = lq_feedback_nash_numpy(lq, sizes)
    assert np.allclose(sol.P, P, atol=1e-10) and np.allclose(sol.alpha, alpha, atol=1e-10)
    lq, sizes = point_mass_lq()
    sol = lq_feedback_nash(lq, sizes)
    P, alpha = lq_feedback_nash_numpy(lq, sizes)
    assert np.allclose(sol.P, P, atol=1e-12) and np.allclose(sol.alpha, alpha, atol=1e-12)


def test_fused_lq_step_equals_approximation_plus_riccati():
    pr = cross_term_problem()
    rng = np.random.default_rng(1)
    X, U, Pm = rng.normal(size=(26, 3)), rng.normal(size=(25, 3)), rng.normal(size=(25, 2))
    lq = pr.lq_approximation(X, U, Pm)
    assert np.abs(lq["S"]).max() > 0
    for eps in ((0.0, 0.0), (3.0, 2.0)):
        ref = lq_feedback_nash(regularize(lq, [2, 1], *eps), [2, 1])
        gains = pr.feedback_nash(X, U, Pm, *eps)
        assert np.allclose(gains.P, ref.P, atol=1e-10) and np.allclose(gains.alpha, ref.alpha, atol=1e-10)
        assert gains.Z is None and gains.zeta is None       # the fused pass keeps only the gains


def test_in_place_maps_match_plain_casadi_calls():
    pr = cross_term_problem()
    rng = np.random.default_rng(2)
    X, U, Pm = rng.normal(size=(26, 3)), rng.normal(size=(25, 3)), rng.normal(size=(25, 2))
    P, alpha = rng.normal(size=(25, 3, 3)) * 0.1, rng.normal(size=(25, 3))
    Xr, Ur = pr.rollout(X[0], U, X, P, alpha, Pm)
    x = X[0]
    for t in range(25):
        u = U[t] - P[t] @ (x - X[t]) - alpha[t]
        assert np.allclose(Ur[t], u, atol=1e-13)
        x = np.asarray(pr.dynamics(x, u, Pm[t])).ravel()
        assert np.allclose(Xr[t + 1], x, atol=1e-13)
    costs = sum(np.asarray(pr.stage(X[t], U[t], Pm[t])).ravel() for t in range(25)) \
        + np.asarray(pr.terminal(X[25])).ravel()
    assert np.allclose(pr.costs(X, U, Pm), costs, atol=1e-12)
    t = 7
    A = np.asarray(ca.Function("A", [pr.x, pr.u, pr.p], [ca.jacobian(pr.x_next, pr.x)])(X[t], U[t], Pm[t]))
    assert np.allclose(pr.lq_approximation(X, U, Pm)["A"][t], A, atol=1e-14)


def test_wrong_shapes_name_the_problem_and_array():
    pr = cross_term_problem()
    X, U, Pm = np.zeros((26, 3)), np.zeros((25, 3)), np.zeros((25, 2))
    with pytest.raises(ValueError, match=r"cross: X has shape \(25, 3\), expected \(26, 3\)"):
        pr.costs(X[:-1], U, Pm)
    with pytest.raises(ValueError, match=r"cross: Pm has shape"):
        pr.feedback_nash(X, U, Pm[:, :1])


@needs_cc
def test_compiled_path_reproduces_default_exactly():
    rng = np.random.default_rng(3)
    lq, sizes = random_lq(rng)
    a, b = lq_feedback_nash(lq, sizes), lq_feedback_nash(lq, sizes, jit=True)
    for k in ("P", "alpha", "Z", "zeta"):
        assert np.allclose(getattr(a, k), getattr(b, k), atol=1e-10, rtol=0)
    pr, pj = cross_term_problem(), cross_term_problem(jit=True)
    X, U, Pm = rng.normal(size=(26, 3)), rng.normal(size=(25, 3)), rng.normal(size=(25, 2))
    for k, v in pr.lq_approximation(X, U, Pm).items():
        assert np.allclose(v, pj.lq_approximation(X, U, Pm)[k], atol=1e-10, rtol=0)
    assert np.allclose(pr.costs(X, U, Pm), pj.costs(X, U, Pm), atol=1e-10, rtol=0)
    # the compiled backward pass (three pieces, cross terms S and parameters p) = the fused one
    for eps in ((0.0, 0.0), (3.0, 2.0)):
        a, b = pr.feedback_nash(X, U, Pm, *eps), pj.feedback_nash(X, U, Pm, *eps)
        for k in ("P", "alpha"):
            assert np.allclose(getattr(a, k), getattr(b, k), atol=1e-10, rtol=0)


@needs_cc
def test_fast_math_fixed_point_agrees_with_the_default():
    """``fast_math`` (fused multiply-adds) changes the last digits, which the loose benchmark
    solve amplifies (so the flags are in effect), but not the tight fixed point."""
    mod, sc = scenario_module("unicycle_benchmark"), load_scenario("unicycle_benchmark")
    pr = mod.benchmark_problem(sc)
    fast = dataclasses.replace(pr, jit=True, fast_math=True)
    loose = [solve_ilqgames(p, sc.x0, options=mod.benchmark_options()) for p in (pr, fast)]
    assert np.max(np.abs(loose[0].X - loose[1].X)) > 0
    tight = mod.benchmark_options(tolerance=1e-8, max_iterations=300)
    a, b = (solve_ilqgames(p, sc.x0, options=tight) for p in (pr, fast))
    assert a.converged and b.converged
    assert np.max(np.abs(a.X - b.X)) < 1e-9 and np.max(np.abs(a.cost - b.cost)) < 1e-8


def test_fast_math_needs_compiled_functions(monkeypatch):
    from intentdemo import ConfigError
    from intentdemo.experiment.config import load_config
    monkeypatch.delenv("INTENTDEMO_JIT", raising=False)
    with pytest.raises(ConfigError, match="'solver.fast_math' needs compiled Functions"):
        load_config("h4_furniture_theta_1.1", overrides={"solver.fast_math": True})


@needs_cc
@pytest.mark.parametrize("euler", [False, True])
def test_compiled_benchmark_solve_reproduces_default(euler):
    """Even the path-sensitive loose solve (spec §8) is reproduced bit for bit: the C code
    (CasADi's and the hand-written kernel's) rounds like CasADi's virtual machine (no fused
    multiply-adds, no fast-math), with exact and with Euler Jacobians (constant entries in B)."""
    mod, sc = scenario_module("unicycle_benchmark"), load_scenario("unicycle_benchmark")
    pr, lin = mod.benchmark_problem(sc), mod.benchmark_problem(sc, euler=True) if euler else None
    a = solve_ilqgames(pr, sc.x0, options=mod.benchmark_options(), linearization=lin)
    b = solve_ilqgames(dataclasses.replace(pr, jit=True), sc.x0, options=mod.benchmark_options(),
                       linearization=lin and dataclasses.replace(lin, jit=True))
    assert a.iterations == b.iterations
    assert np.array_equal(a.X, b.X) and np.array_equal(a.cost, b.cost)
    assert np.array_equal(a.policy.P, b.policy.P)


#: the propagate kernels and the SX they replace, (Z, ZB, ζ, A, Fᵀ, β, Pᵀ, C, c) → (Z⁻, ζ⁻)
PROPAGATE = {
    "feedback": (propagate_kernel, lambda Z, ZB, z, A, Ft, beta, Pt, C, c:
                 propagate(Z, ZB, z, A, Ft.T, beta, Pt.T, C, c)),
    "open_loop": (open_loop_propagate_kernel, lambda M, MB, m, A, Ft, beta, Pt, C, c:
                  open_loop_propagate(M, MB, m, A, beta, Pt.T, C, c))}


@needs_cc
@pytest.mark.parametrize("information", PROPAGATE)
@pytest.mark.parametrize("n, N", [(5, 2), (8, 3)])
def test_propagate_kernel_rounds_like_its_sx(n, N, information):
    """The hand-written C of Zᵢ⁻ = Cᵢ + FᵀZᵢF, ζᵢ⁻ = cᵢ + Fᵀ(ζᵢ + Zᵢβ) for all players equals
    the SX of ``riccati.propagate`` bit for bit, and that of the open-loop costate maps
    Mᵢ⁻ = Cᵢ + Aᵀ(MᵢA − (MᵢB)P), mᵢ⁻ = cᵢ + Aᵀ(mᵢ + Mᵢβ) the SX of
    ``open_loop.open_loop_propagate``, for an A with free entries, constants (1, −0.3, an
    explicit 0) and an empty column (n = 5: padded blocks; n = 8: whole blocks)."""
    m = 3
    kernel_of, expression = PROPAGATE[information]
    a = ca.SX.sym("a", 4)
    A = ca.SX(n, n)
    for i in range(n - 1):
        A[i, i] = 1 if i % 2 == 0 else a[0]
    A[3, 3], A[0, 1], A[2, 1], A[4, 3], A[1, 0] = -0.3, a[1], a[2], a[3], 0
    A, free, _ = structured_symbol("d", A)
    Z, ZB, zeta = ca.SX.sym("Z", n, N * n), ca.SX.sym("ZB", n, N * m), ca.SX.sym("zeta", n, N)
    Ft, beta, Pt = ca.SX.sym("Ft", n, n), ca.SX.sym("beta", n), ca.SX.sym("Pt", n, m)
    C, c = ca.SX.sym("C", n, N * n), ca.SX.sym("c", n, N)
    out = [expression(Z[:, i * n:(i + 1) * n], ZB[:, i * m:(i + 1) * m], zeta[:, i], A, Ft, beta,
                      Pt, C[:, i * n:(i + 1) * n], c[:, i]) for i in range(N)]
    sx = ca.Function("prop_sx", [Z, ZB, zeta, free, Ft, beta, Pt, C, c],
                     [ca.horzcat(*(ca.densify(o[k]) for o in out)) for k in range(2)])
    prefix = "prop" if information == "feedback" else "ol_prop"
    kernel = compiled.compile_library([kernel_of(f"{prefix}_kernel_{n}", A, m, N)])
    rng = np.random.default_rng(7)
    for _ in range(3):
        values = [rng.normal(size=sx.size_in(i)) for i in range(sx.n_in())]
        for out_sx, out_k in zip(sx(*values), kernel(*values)):
            assert np.array_equal(np.asarray(out_sx), np.asarray(out_k))
            assert np.abs(np.asarray(out_sx)).max() > 0


@needs_cc
@pytest.mark.parametrize("n, steps", [(12, 30), (80, 4)])
def test_long_bodies_compiled_in_chunks_equal_the_whole(tmp_path, monkeypatch, n, steps):
    """An SX body cut into chunks (each its own C file, variables handed over through an
    array) computes what the virtual machine computes, bit for bit (n = 80: with the input
    pointers tested once, see ``compiled._unchecked``)."""
    monkeypatch.setenv("INTENTDEMO_CACHE", str(tmp_path))
    monkeypatch.setattr(compiled, "CHUNK_STATEMENTS", 10 * n)
    x = ca.SX.sym("x", n)
    y, outs = x, []
    for k in range(steps):
        y = ca.tanh(ca.sin(y) * x[k % n] + ca.fmax(y, 0.3) ** 2 - y[::-1] / (1 + x ** 2))
        outs.append(ca.sum1(y))
    f = ca.Function(f"chunk_probe_{n}", [x], [ca.vertcat(*outs), y])
    assert len(compiled._chunked(f.name(), compiled._source(f)[1])[1]) > 3
    g = compiled.compile_library([f])
    v = np.random.default_rng(5).normal(size=n)
    for a, b in zip(f(v), g(v)):
        assert np.all(np.isfinite(np.asarray(a))) and np.array_equal(np.asarray(a), np.asarray(b))


@needs_cc
def test_compile_cache_is_reused(tmp_path, monkeypatch):
    monkeypatch.setenv("INTENTDEMO_CACHE", str(tmp_path))
    x = ca.SX.sym("x", 2)
    f = ca.Function("cache_probe", [x], [ca.sin(x) * 3])
    g = compile_function(f)
    libs = list(tmp_path.glob("cache_probe_*.so"))
    assert len(libs) == 1 and np.allclose(g([1.0, 2.0]).full(), f([1.0, 2.0]).full())
    mtime = libs[0].stat().st_mtime_ns

    def no_compiler(*args, **kwargs):
        raise AssertionError("compiled again")

    monkeypatch.setattr(build_cache.subprocess, "Popen", no_compiler)  # a cache hit compiles nothing
    assert np.allclose(compile_function(f)([1.0, 2.0]).full(), f([1.0, 2.0]).full())
    assert libs[0].stat().st_mtime_ns == mtime
    monkeypatch.setenv("CC", "/nonexistent/cc")
    with pytest.raises(SolverError, match="needs a C compiler: '/nonexistent/cc' is not on PATH"):
        compile_function(f)


def test_suite_rows_and_json(tmp_path):
    import time
    row = measure("sleep", lambda: time.sleep(0.002), lambda: time.sleep(0.004), 5, 3, "x")
    d = row.to_dict()
    assert set(d) >= {"name", "median_s", "baseline_s", "ratio", "runs"} and d["runs"] == 5
    assert 0.002 <= d["median_s"] < d["baseline_s"] and d["ratio"] == d["median_s"] / d["baseline_s"]
    out = tmp_path / "bench.json"
    assert main(["--only", "nothing", "--json", str(out)]) == 0
    assert json.loads(out.read_text()) == []


@needs_cc
def test_solver_jit_key_runs_compiled_with_the_default_results(tmp_path, monkeypatch):
    """``solver.jit: true`` compiles the game, demonstration and closed-loop Functions; every run
    of the furniture experiment (iLQGames + iLQR, Gaussian beliefs) equals the default path."""
    from intentdemo.experiment.config import load_config
    from intentdemo.experiment.pipeline import run_experiment
    from conftest import REPO
    monkeypatch.setenv("INTENTDEMO_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv("INTENTDEMO_JIT", raising=False)
    cfg = load_config(REPO / "configs" / "h4_furniture_theta_1.1.yaml")
    default = run_experiment(cfg)
    cfg.solver.jit = True
    fast = run_experiment(cfg)
    assert any((tmp_path / "cache").iterdir())              # something was compiled
    assert fast.demonstration.iterations == default.demonstration.iterations
    for model in default.runs:
        assert np.max(np.abs(fast.runs[model].x - default.runs[model].x)) < 1e-10
        assert np.max(np.abs(fast.runs[model].means - default.runs[model].means)) < 1e-10


def test_problems_of_one_structure_share_their_maps():
    """Two builds of a scenario that differ only in x₀ and θ* (a sweep's points) share the built
    Functions; a number inside the expressions (a cost weight) makes another structure."""
    from intentdemo.experiment.config import load_config
    from intentdemo.experiment.pipeline import build_scenario
    from intentdemo.games.equilibrium import game_problem

    def problem(**overrides):
        cfg = load_config("h3_platooning_regret", overrides={"plots": False, **overrides})
        return game_problem(build_scenario(cfg, "test"))

    a = problem(**{"parameters.theta": [0.3], "parameters.start_seed": 1})
    b = problem(**{"parameters.theta": [0.7], "parameters.start_seed": 2})
    assert a is not b and a.fingerprint == b.fingerprint
    assert a._backward_eval is b._backward_eval and a._rollout_eval is b._rollout_eval
    pr = cross_term_problem()
    heavier = dataclasses.replace(pr, stage_costs=[1.5 * pr.stage_costs[0], pr.stage_costs[1]])
    assert heavier.fingerprint != pr.fingerprint
    X, U, Pm = np.zeros((26, 3)), np.ones((25, 3)), np.ones((25, 2))   # terminal costs 0
    assert heavier.costs(X, U, Pm)[0] == pytest.approx(1.5 * pr.costs(X, U, Pm)[0])


def test_shared_maps_are_safe_across_threads():
    """Threads (a Dask worker's) evaluating problems that share one evaluator get their own
    results (the evaluator's buffer is used by one call at a time)."""
    import sys
    import threading
    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)          # switch threads as often as possible
    try:
        a, b = cross_term_problem(), cross_term_problem()
        assert a._costs_eval is b._costs_eval
        rng = np.random.default_rng(5)
        inputs = [(rng.normal(size=(26, 3)), rng.normal(size=(25, 3)), rng.normal(size=(25, 2)))
                  for _ in range(8)]
        expected = [a.costs(*xs) for xs in inputs]
        wrong = []

        def work(pr, k):
            for _ in range(500):
                if not np.array_equal(pr.costs(*inputs[k]), expected[k]):
                    wrong.append(k)

        threads = [threading.Thread(target=work, args=((a, b)[k % 2], k)) for k in range(8)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    finally:
        sys.setswitchinterval(interval)
    assert not wrong


def test_threads_wanting_one_map_build_it_once(monkeypatch):
    """Threads that want the same map of one structure at once (a Dask worker's points) wait for
    one build of it instead of each building (compiling) their own."""
    import threading
    import time
    from intentdemo.solvers import problem as problem_module
    built, finalize = [], problem_module.finalize

    def slow_finalize(f, *args, **kwargs):
        built.append(f.name())
        time.sleep(0.2)                   # a long build: the other thread arrives meanwhile
        return finalize(f, *args, **kwargs)
    monkeypatch.setattr(problem_module, "finalize", slow_finalize)
    problem_module.clear_shared_maps()
    problems, start, got = [cross_term_problem(), cross_term_problem()], threading.Barrier(2), []

    get = type(problems[0])._costs_eval.func  # the shared lookup itself (Python 3.11's
                                              # cached_property also serialises its computations)

    def work(pr):
        start.wait()
        got.append(get(pr))
    threads = [threading.Thread(target=work, args=(pr,)) for pr in problems]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert built == ["cross_costs"] and got[0] is got[1]


def test_bound_step_calls_reproduce_the_dm_calls_bit_for_bit(monkeypatch):
    """The simulator's buffer-bound calls give the DM calls' runs exactly, on furniture (Gaussian
    beliefs) with actuation noise on both players and learners whose true prior and noise differ
    from the demonstrator's model (two belief systems stepped per step), for every model."""
    from intentdemo.experiment import simulate as sim
    from intentdemo.experiment.config import load_config
    from intentdemo.experiment.pipeline import run_experiment
    cfg = load_config("h4_furniture_theta_1.1", overrides={
        "noise.sigma.human": 0.05, "noise.sigma.robot": 0.1, "noise.seed": 4,
        "learners": {"robot": {"prior_mean": [0.4], "noise_cov": 0.3}},
        "models": ["active", "passive", "complete", "active_oracle"]})
    fast = run_experiment(cfg)
    monkeypatch.setattr(sim, "StepCalls", DMStepCalls)
    slow = run_experiment(cfg)
    for model, run in slow.runs.items():
        for name in ("x", "u", "means", "covs", "stage_cost"):
            assert np.array_equal(getattr(fast.runs[model], name), getattr(run, name)), (model, name)
    assert not np.array_equal(fast.runs["active"].x, fast.runs["active_oracle"].x)  # learners act


def test_bound_step_calls_lay_out_several_players_and_intents_like_casadi():
    """Two uncertain players (a Gaussian belief, a gradient MLE) over a 2-d θ: the buffers' layout
    (θ̂ is d × N_u, one column per player) gives the DM calls' numbers at random arguments."""
    from intentdemo.games.belief_system import BeliefSystem
    from intentdemo.model.estimators import GaussianBelief, GradientMLE
    from intentdemo.model.scenario import ScenarioBuilder
    from intentdemo.experiment.simulate import StepCalls
    sc = ScenarioBuilder("three", dt=0.1, horizon=5)
    x, y = sc.state("x y")
    g, h = sc.intent("g h")
    a, = sc.player("a", "u")
    b, = sc.player("b", "u", estimator=GaussianBelief([0.1, 0.2], np.diag([1.0, 2.0])))
    c1, c2 = sc.player("c", "v w", estimator=GradientMLE(0.1, [0.3, -0.2]))
    sc.discrete_dynamics([x + a + b + c1 * y, y + a * x + c2])
    sc.cost("a", stage=(x - g) ** 2 + (y - h) ** 2 + a ** 2)
    sc.cost("b", stage=(x - h) ** 2 + b ** 2 + y ** 2)
    sc.cost("c", stage=(y - g) ** 2 + c1 ** 2 + 2 * c2 ** 2 + x * y)
    system = BeliefSystem(sc.build(x0=[0.0, 1.0], theta=[1.0, -1.0]), 1.0, 0.5)
    rng = np.random.default_rng(1)
    z, u, p = rng.normal(size=system.nz), rng.normal(size=4), rng.normal(size=system.n_p)
    theta_hat = rng.normal(size=(2, 2))
    fast, slow = StepCalls(system), DMStepCalls(system)
    assert np.array_equal(fast.estimates(z), slow.estimates(z))
    for mine, theirs in zip(fast.learner_actions(z[:2], theta_hat, p),
                            slow.learner_actions(z[:2], theta_hat, p), strict=True):
        assert mine.shape == theirs.shape and np.array_equal(mine, theirs)
    assert np.array_equal(fast.observe(z, u, p), slow.observe(z, u, p))


@needs_cc
def test_compiled_platooning_maps_round_like_the_virtual_machine():
    """Platooning's game and demonstration problems (sin/cos in the RK4 dynamics, constants κ,
    Gaussian beliefs) compiled equal CasADi's virtual machine bit for bit at a non-trivial
    nominal: rollout, costs, LQ approximation, the backward pass (pieces and kernels) and the
    demonstration's chunked LQR recursion. A compiler option that changes the rounding (e.g. of
    the math functions under -march=native) fails here, on the scenario where it was once seen."""
    from intentdemo.games.belief_system import BeliefSystem
    from intentdemo.games.equilibrium import game_problem
    sc = load_scenario("platooning")
    rng = np.random.default_rng(3)
    system = {jit: BeliefSystem(sc, 1.0, 0.5, jit=jit) for jit in (False, True)}
    for name, vm, cc, x0 in [
            ("game", game_problem(sc, jit=False), game_problem(sc, jit=True),
             np.concatenate([sc.x0, sc.theta_true])),
            ("demonstration", system[False].problem, system[True].problem,
             system[False].z0(sc.x0, sc.theta_true))]:
        T, n, m = vm.horizon, vm.n, vm.m
        Pm = 0.1 * rng.standard_normal((T, vm.n_p))
        U = 0.3 * rng.standard_normal((T, m))
        no_feedback = (np.zeros((T + 1, n)), np.zeros((T, m, n)), np.zeros((T, m)))
        X, U_vm = vm.rollout(x0, U, *no_feedback, Pm)
        X_cc, U_cc = cc.rollout(x0, U, *no_feedback, Pm)
        assert np.array_equal(X, X_cc) and np.array_equal(U_vm, U_cc), name
        assert np.all(np.isfinite(X)), name
        assert np.array_equal(vm.costs(X, U, Pm), cc.costs(X, U, Pm)), name
        lq_vm, lq_cc = vm.lq_approximation(X, U, Pm), cc.lq_approximation(X, U, Pm)
        for key in lq_vm:
            assert np.array_equal(lq_vm[key], lq_cc[key]), (name, key)
        g_vm, g_cc = vm.feedback_nash(X, U, Pm, 1.0, 1.0), cc.feedback_nash(X, U, Pm, 1.0, 1.0)
        assert np.array_equal(g_vm.P, g_cc.P) and np.array_equal(g_vm.alpha, g_cc.alpha), name
    sizes = [vm.m]
    r_vm, r_cc = (lq_feedback_nash(lq_vm, sizes, jit=jit) for jit in (False, True))
    assert np.array_equal(r_vm.P, r_cc.P) and np.array_equal(r_vm.zeta, r_cc.zeta)


@needs_cc
def test_vectorised_products_round_like_the_virtual_machine(tmp_path, monkeypatch):
    """CasADi's dense and sparse matrix products, replaced in compiled MX code by vector loops
    (``compiled._PRODUCTS``: blocks of 8 × 4 entries, contiguous columns), give the virtual
    machine's results bit for bit, for sizes with and without remainders, sparse and dense
    factors and a nonzero accumulator."""
    monkeypatch.setenv("INTENTDEMO_CACHE", str(tmp_path))
    rng = np.random.default_rng(11)
    args, outs, values = [], [], []
    for rows, inner, cols in [(169, 13, 13), (8, 6, 4), (13, 13, 5), (3, 7, 9), (17, 2, 11)]:
        X, Y, C = ca.MX.sym("X", rows, inner), ca.MX.sym("Y", inner, cols), ca.MX.sym("C", rows, cols)
        pattern = ca.sparsify(ca.DM((rng.random((inner, cols)) < 0.6).astype(float))).sparsity() if cols > 4 else None
        Ys = ca.MX.sym("Ys", pattern) if pattern is not None else Y
        args += [X, Ys, C]
        outs += [C + X @ Ys, X @ Ys, ca.densify(X @ ca.densify(Ys)) - C]
        values += [rng.normal(size=(rows, inner)),
                   ca.DM(Ys.sparsity(), rng.normal(size=Ys.sparsity().nnz())),
                   rng.normal(size=(rows, cols))]
    f = ca.Function("products_probe", args, [ca.densify(o) for o in outs])
    assert "casadi_mtimes_dense(" in compiled._source(f)[1]
    g = compiled.compile_library([f])
    for a, b in zip(f(*values), g(*values)):
        assert np.all(np.isfinite(np.asarray(a))) and np.array_equal(np.asarray(a), np.asarray(b))
