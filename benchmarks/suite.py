"""The benchmark suite: ``python -m intentdemo.benchmarks [--quick] [--json FILE] [--only SUBSTRING]``.

Every row is a median over repeated runs, and its ratio is taken against a baseline timed in the
same run, interleaved with it (the machine is shared and noisy: compare ratios, not seconds
across runs). Baselines are the plain-numpy implementations of :mod:`intentdemo.benchmarks.baseline` where
one exists, otherwise the slower alternative named in the row (a cold start, a cold compile, a
full re-plan). Rows on the path-sensitive unicycle game carry the iterations and the costs of
the equilibrium reached (``info``). ``jit`` rows run the Functions as compiled C (the first run
compiles them into the disk cache, timed in the ``build`` rows; later runs load them).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import os
import resource
import statistics
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from intentdemo.io.catalog import config_folder
from intentdemo.io.errors import IntentDemoError
from intentdemo.model.scenario import load_scenario, scenario_module
from intentdemo.solvers.augmented_lagrangian import ConstrainedGameOptions, solve_constrained_ilqgames
from intentdemo.solvers.ilqgames import ILQGamesResult, solve_ilqgames
from intentdemo.solvers.nash_check import constrained_gains, unilateral_gains
from intentdemo.solvers.lq.open_loop import lq_open_loop_nash
from intentdemo.solvers.open_loop_check import open_loop_unilateral_gains
from intentdemo.solvers.problem import ILQProblem, clear_shared_maps
from intentdemo.solvers.lq.riccati import lq_feedback_nash

from .baseline import DMStepCalls, UnicycleGameNumpy, lq_feedback_nash_numpy, regularize
from .constrained_intersection import OPTIONS as INTERSECTION_OPTIONS
from .constrained_intersection import intersection



#: The reference C++ iLQGames (``timing`` branch, Release -O3) is not run here: measured side by
#: side on this machine type, its cold solve of the three-player unicycle game takes 0.051 × the
#: time of the numpy baseline of the same game (issue 16: 11 ms vs 19.5×), so "× C++" columns
#: divide by 0.051 × the numpy baseline timed in the same row.
CPP_PER_NUMPY = 0.051


@dataclass
class Row:
    name: str
    median_s: float
    baseline_s: float | None
    runs: int
    info: str = ""
    min_s: float | None = None
    cpp_s: float | None = None         #: the C++ reference's estimated time (CPP_PER_NUMPY)

    @property
    def ratio(self) -> float | None:
        return None if self.baseline_s is None else self.median_s / self.baseline_s

    @property
    def cpp_ratio(self) -> float | None:
        return None if self.cpp_s is None else self.median_s / self.cpp_s

    def to_dict(self) -> dict:
        return dict(name=self.name, median_s=self.median_s, min_s=self.min_s,
                    baseline_s=self.baseline_s, ratio=self.ratio, cpp_s=self.cpp_s,
                    cpp_ratio=self.cpp_ratio, runs=self.runs, info=self.info)


@contextlib.contextmanager
def environment(name: str, value: str):
    """The environment variable ``name`` set to ``value`` for the duration."""
    old = os.environ.get(name)
    os.environ[name] = value
    try:
        yield
    finally:
        if old is None:
            del os.environ[name]
        else:
            os.environ[name] = old


def jit_environment(jit: bool):
    """$INTENTDEMO_JIT set to ``jit`` for the duration (the default of every problem/recursion)."""
    return environment("INTENTDEMO_JIT", "1" if jit else "0")


def _time(fn: Callable) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def measure(name: str, fn: Callable, baseline: Callable | None, runs: int,
            baseline_runs: int | None = None, info: str = "") -> Row:
    """Median of ``runs`` timings of fn, interleaved with those of the baseline (after one
    warm-up call of each)."""
    fn()
    if baseline is not None:
        baseline()
    nb = runs if baseline_runs is None else baseline_runs
    ts, tb = [], []
    for k in range(max(runs, nb if baseline else 0)):
        if k < runs:
            ts.append(_time(fn))
        if baseline is not None and k < nb:
            tb.append(_time(baseline))
    return Row(name, statistics.median(ts), statistics.median(tb) if tb else None, runs, info,
               min(ts))


@contextlib.contextmanager
def empty_cache():
    """A fresh, empty $INTENTDEMO_CACHE for the duration (to time cold compiles)."""
    with tempfile.TemporaryDirectory() as tmp, environment("INTENTDEMO_CACHE", tmp):
        yield


def timed_compile(fn: Callable) -> tuple[float, float]:
    """(wall time, CPU time of the compiler processes) of ``fn``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    wall = _time(fn)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime


# -- problems -------------------------------------------------------------------------------------
def point_mass_lq(T: int = 100) -> tuple[dict, list[int]]:
    """The 2-player point-mass LQ game of the C++/Julia timing suite: x = (position, velocity),
    ΔT = 0.1, each player one force, Q₁ = I = −Q₂, R₁₁ = R₂₂ = 1, no linear terms."""
    dt = 0.1
    A = np.eye(2) + dt * np.array([[0.0, 1.0], [0.0, 0.0]])
    B = dt * np.array([[0.05, 0.032], [1.0, 0.11]])
    Q = np.zeros((T + 1, 2, 2, 2))
    Q[:, 0], Q[:, 1] = np.eye(2), -np.eye(2)
    R = np.zeros((T, 2, 2, 2))
    R[:, 0, 0, 0] = R[:, 1, 1, 1] = 1.0
    return dict(A=np.tile(A, (T, 1, 1)), B=np.tile(B, (T, 1, 1)), Q=Q, l=np.zeros((T + 1, 2, 2)),
                R=R, r=np.zeros((T, 2, 2)), S=np.zeros((T, 2, 2, 2))), [1, 1]


class Unicycle:
    """The benchmark game: scenario, exact and Euler-linearisation problems (default and jit)."""

    def __init__(self):
        self.module = scenario_module("unicycle_benchmark")
        self.scenario = load_scenario("unicycle_benchmark")
        sc = self.scenario
        exact, euler = (self.module.benchmark_problem(sc, euler=e) for e in (False, True))
        modes = {False: dict(jit=False), True: dict(jit=True), "fast": dict(jit=True, fast_math=True)}
        self.problems = {k: dataclasses.replace(exact, **v) for k, v in modes.items()}
        self.euler = {k: dataclasses.replace(euler, **v) for k, v in modes.items()}
        self.numpy = UnicycleGameNumpy(sc.parameters)
        T = sc.horizon
        self.Pm = np.zeros((T, 0))
        self.X0, self.U0 = self.problems[False].rollout(
            sc.x0, np.zeros((T, 6)), np.zeros((T + 1, 12)), np.zeros((T, 6, 12)), np.zeros((T, 6)),
            self.Pm)

    def solve(self, jit: bool | str, euler: bool = False, information: str = "feedback",
              **options) -> ILQGamesResult:
        """``jit``: False (default), True (compiled) or "fast" (compiled with fast_math);
        ``information``: the equilibrium sought (feedback or open-loop Nash)."""
        return solve_ilqgames(self.problems[jit], self.scenario.x0,
                              options=self.module.benchmark_options(**options),
                              linearization=self.euler[jit] if euler else None,
                              information=information)

    def iteration(self, jit: bool):
        """One iteration from the zero-control rollout: the LQ game, the line search (α·0.75,
        halved until the rollout stays within the trust region 2: two rollouts here), costs."""
        pr, X, U, Pm = self.problems[jit], self.X0, self.U0, self.Pm
        gains = pr.feedback_nash(X, U, Pm, 5.0, 5.0)
        step = 0.75
        while True:
            Xn, Un = pr.rollout(self.scenario.x0, U, X, gains.P, step * gains.alpha, Pm)
            if np.max(np.abs(Xn - X)) <= 2.0:
                return pr.costs(Xn, Un, Pm)
            step *= 0.5

    def iteration_numpy(self):
        g, X, U = self.numpy, self.X0, self.U0
        A, B = g.euler_jacobians(X)
        P, alpha = lq_feedback_nash_numpy(dict(A=A, B=B, **g.quadratize(X, U, (5.0, 5.0))), [2, 2, 2])
        step = 0.75
        while (new := g.rollout(self.scenario.x0, X, U, P, step * alpha, 2.0)) is None:
            step *= 0.5
        return g.costs(*new)


def _info(res: ILQGamesResult) -> str:
    """Iterations, status, costs and the accepted steps (run-length: 0.75×7)."""
    steps, runs = [h["step"] for h in res.history], []
    for st in steps:
        if runs and runs[-1][0] == st:
            runs[-1][1] += 1
        else:
            runs.append([st, 1])
    return (f"{res.iterations} it, {res.status}, costs " + "/".join(f"{c:.4f}" for c in res.cost)
            + ", steps " + " ".join(f"{st:g}" + (f"×{k}" if k > 1 else "") for st, k in runs))


# -- rows -----------------------------------------------------------------------------------------
def _diff(a, b) -> float:
    """Largest absolute difference between two results (arrays or tuples of arrays)."""
    a, b = (a, b) if isinstance(a, tuple) else ((a,), (b,))
    return max(float(np.max(np.abs(np.asarray(x) - np.asarray(y)))) for x, y in zip(a, b))


def lq_rows(runs: int, uni: Unicycle) -> list[Row]:
    rows = []
    lq, sizes = point_mass_lq()
    lq_u = regularize(uni.problems[False].lq_approximation(uni.X0, uni.U0, uni.Pm), [2, 2, 2], 5, 5)
    for label, data, sz in (("point_mass_2p T=100", lq, sizes), ("unicycle_3p n=12 T=99", lq_u, [2, 2, 2])):
        ref = lq_feedback_nash_numpy(data, sz)
        default = lq_feedback_nash(data, sz, jit=False)
        for jit in (False, True):
            sol = lq_feedback_nash(data, sz, jit=jit)
            info = f"|P, α − numpy| ≤ {_diff((sol.P, sol.alpha), ref):.1e}"
            if jit:
                info += f", |jit − default| ≤ {_diff((sol.P, sol.alpha), (default.P, default.alpha)):.1e}"
            rows.append(measure(f"lq_fne {label} [{'jit' if jit else 'default'}]",
                                lambda d=data, s=sz, j=jit: lq_feedback_nash(d, s, jit=j),
                                lambda d=data, s=sz: lq_feedback_nash_numpy(d, s), runs * 5,
                                runs, info))
            rows.append(measure(f"lq_olne {label} [{'jit' if jit else 'default'}]",
                                lambda d=data, s=sz, j=jit: lq_open_loop_nash(d, s, jit=j),
                                lambda d=data, s=sz, j=jit: lq_feedback_nash(d, s, jit=j),
                                runs * 5, info="baseline: lq_fne of the same data and mode "
                                "(the C++'s open-loop LQ solve takes about 2× its feedback solve)"))
    return rows


def unicycle_rows(runs: int, uni: Unicycle) -> list[Row]:
    rows = []
    for jit in (False, True):
        tag = "jit" if jit else "default"
        rows.append(measure(f"ilqgames_iteration unicycle [{tag}]", lambda j=jit: uni.iteration(j),
                            uni.iteration_numpy, runs * 3 if jit else runs, runs))
    np_res = {}

    def numpy_solve():
        np_res["r"] = uni.numpy.solve(uni.scenario.x0)

    default = {euler: uni.solve(False, euler) for euler in (False, True)}
    for jit, euler in ((False, False), (True, False), (True, True), ("fast", False), ("fast", True)):
        res = uni.solve(jit, euler)
        tag = {False: "default", True: "jit", "fast": "jit, fast_math"}[jit] \
            + (", euler jacobians" if euler else "")
        row = measure(f"ilqgames_solve unicycle cold [{tag}]", lambda j=jit, e=euler: uni.solve(j, e),
                      numpy_solve, runs * 3 if jit else runs, max(3, runs // 3), _info(res))
        row.cpp_s = CPP_PER_NUMPY * row.baseline_s
        row.info = f"{row.median_s / res.iterations * 1e3:.3f} ms/it; " + row.info
        if jit:
            row.info += f"; |X, P jit − default| ≤ {_diff((res.X, res.policy.P), (default[euler].X, default[euler].policy.P)):.1e}"
        rows.append(row)
    X, U, costs, its, ok = np_res["r"]
    next(r for r in rows if r.name.endswith("[jit, euler jacobians]")).info += (f"; numpy baseline (spec's algorithm): {its} it, costs "
                      + "/".join(f"{c:.4f}" for c in costs))
    tight = uni.solve(True, tolerance=1e-6, max_iterations=200)
    gains = unilateral_gains(uni.problems[True], tight.policy, uni.scenario.x0)
    rows.append(measure("ilqgames_solve unicycle to 1e-6 fixed point [jit]",
                        lambda: uni.solve(True, tolerance=1e-6, max_iterations=200), None,
                        max(3, runs // 2), info=_info(tight) + "; unilateral re-optimisation gains "
                        + "/".join(f"{g.relative_gain:.1e}" for g in gains)))
    return rows


def open_loop_rows(runs: int, uni: Unicycle) -> list[Row]:
    """The open-loop Nash solve of the benchmark game (cold, the benchmark's settings), each
    against the feedback solve in the same mode interleaved with it (ratio OL/FB; the
    iterations differ, so the info gives the ratio per iteration too), and the tight open-loop
    fixed point with its best-response gains over own sequences."""
    rows = []
    for jit in (False, True):
        ol, fb = uni.solve(jit, information="open_loop"), uni.solve(jit)
        row = measure(f"ilqgames_solve unicycle cold open loop [{'jit' if jit else 'default'}]",
                      lambda j=jit: uni.solve(j, information="open_loop"),
                      lambda j=jit: uni.solve(j), runs * 3 if jit else runs)
        per_it = row.ratio * fb.iterations / ol.iterations
        row.info = (f"baseline: the feedback solve ({fb.iterations} it); {per_it:.2f}× per "
                    f"iteration; {row.median_s / ol.iterations * 1e3:.3f} ms/it; " + _info(ol))
        rows.append(row)
    tight = uni.solve(True, information="open_loop", tolerance=1e-6, max_iterations=200)
    gains = open_loop_unilateral_gains(uni.problems[True], tight.X, tight.U, uni.scenario.x0)
    rows.append(measure("ilqgames_solve unicycle open loop to 1e-6 fixed point [jit]",
                        lambda: uni.solve(True, information="open_loop", tolerance=1e-6,
                                          max_iterations=200), None, max(3, runs // 2),
                        info=_info(tight) + "; best-response gains over own sequences "
                        + "/".join(f"{g.relative_gain:.1e}" for g in gains)))
    return rows


def build_rows(uni: Unicycle) -> list[Row]:
    """One-off costs: building the benchmark game's Functions (default), compiling them to C
    (cold, into an empty cache) and loading them from the disk cache."""
    mod, sc = uni.module, uni.scenario

    def first_iteration(problem: ILQProblem):
        T = problem.horizon
        X, U = problem.rollout(sc.x0, np.zeros((T, 6)), np.zeros((T + 1, 12)), np.zeros((T, 6, 12)),
                               np.zeros((T, 6)), uni.Pm)
        problem.feedback_nash(X, U, uni.Pm, 5.0, 5.0)
        problem.costs(X, U, uni.Pm)

    def build(jit: bool):
        clear_shared_maps()                  # build them, not share them with earlier problems
        first_iteration(dataclasses.replace(mod.benchmark_problem(load_scenario("unicycle_benchmark")),
                                            jit=jit))

    with empty_cache():
        cold, cpu = timed_compile(lambda: build(True))
    build(True)  # make sure the user's cache holds them
    rows = [Row("build unicycle functions [jit, cold compile]", cold, None, 1,
                f"compiler CPU {cpu:.2f} s (the wall time includes waiting for a core)")]
    for jit in (False, True):
        t = statistics.median(_time(lambda j=jit: build(j)) for _ in range(3))
        rows.append(Row(f"build unicycle functions [{'jit, cached' if jit else 'default'}]", t, cold, 3,
                        "baseline: jit compile into an empty cache (once)"))
    return rows


def scaling_rows(runs: int, uni: Unicycle, players=range(2, 7)) -> list[Row]:
    """Growth with the horizon T (three-player benchmark game: one backward pass per knot) and
    with the number of players N (the N-player unicycle game ``n_player_problem``: cold
    compile of its Functions and the jit cold solve; per iteration, as the iteration counts
    differ)."""
    rows, sc = [], uni.scenario
    for T in (25, 50, 100, 200, 400):
        pr = dataclasses.replace(uni.problems[True], horizon=T)
        X, U = pr.rollout(sc.x0, np.zeros((T, 6)), np.zeros((T + 1, 12)), np.zeros((T, 6, 12)),
                          np.zeros((T, 6)), np.zeros((T, 0)))
        row = measure(f"scaling backward pass unicycle_3p T={T} [jit]",
                      lambda p=pr, X=X, U=U: p.feedback_nash(X, U, np.zeros((len(U), 0)), 5.0, 5.0),
                      None, runs * 2)
        row.info = f"{row.median_s / T * 1e6:.2f} µs per knot (min {row.min_s / T * 1e6:.2f})"
        rows.append(row)
    for N in players:
        pr, x0 = uni.module.n_player_problem(N)
        pr = dataclasses.replace(pr, jit=True)
        with empty_cache():
            wall, cpu = timed_compile(lambda p=pr: (p._backward_eval, p._rollout_eval, p._costs_eval))
        rows.append(Row(f"scaling compile unicycle_{N}p [jit, cold]", wall, None, 1,
                        f"compiler CPU {cpu:.2f} s; n = {pr.n}, m = {pr.m}"))
        res = solve_ilqgames(pr, x0, options=uni.module.benchmark_options())
        row = measure(f"scaling ilqgames_solve unicycle_{N}p cold [jit]",
                      lambda p=pr, x=x0: solve_ilqgames(p, x, options=uni.module.benchmark_options()),
                      None, max(3, runs // (N - 1)), info=_info(res))
        row.info = f"{row.median_s / res.iterations * 1e3:.3f} ms/it; " + row.info
        rows.append(row)
    return rows


def demonstration_rows(runs: int) -> list[Row]:
    """iLQR and NLP (cold, warm) on the demonstration problems of platooning and furniture,
    the per-action feedback evaluation and a full re-plan. Skipped if those pieces are absent."""
    try:
        from intentdemo.games.belief_system import BeliefSystem
        from intentdemo.experiment.config import load_config
        from intentdemo.experiment.pipeline import build_scenario
        from intentdemo.games.equilibrium import solve_game
        from intentdemo.solvers.ilqr import solve_ilqr
        from intentdemo.solvers.nlp import DemonstrationNLP, solve_nlp
    except ImportError as exc:
        print(f"  (demonstration rows skipped: {exc})", file=sys.stderr)
        return []
    rows = []
    for name, config in (("platooning", "h3_platooning.yaml"), ("furniture", "h4_furniture_theta_0.3.yaml")):
        path = config_folder() / config
        try:
            cfg = load_config(path)
            sc = build_scenario(cfg, str(path))
            system = BeliefSystem(sc, cfg.rho1, cfg.rho2)
            game = solve_game(sc, options=cfg.solver.game)
            z0, params, pr = system.z0(), game.policy.flat(), system.problem
            demo = solve_ilqr(pr, z0, params=params, options=cfg.solver.demonstration)
            nlp = DemonstrationNLP(pr)
            cold = nlp.start_from("cold", z0, params)
            warm = nlp.start_from("warm_primal_dual", z0, params, demo)
            nlp_res = solve_nlp(nlp, z0, params=params, init=cold)
        except (IntentDemoError, OSError, TypeError, AttributeError, ValueError) as exc:
            print(f"  (demonstration rows of {name} skipped: {type(exc).__name__}: {exc})",
                  file=sys.stderr)
            continue
        warm_res = solve_nlp(nlp, z0, params=params, init=warm)
        info = (f"iLQR {demo.iterations} it, cost {demo.cost:.6g}; NLP {nlp_res.iterations} it "
                f"cold, {warm_res.iterations} warm, objective {nlp_res.cost:.6g}")
        r_cold = measure(f"nlp_demonstration {name} cold", lambda: solve_nlp(nlp, z0, params=params, init=cold), None,
                         max(3, runs // 3), info=info)
        for jit in (False, True):
            p_j = dataclasses.replace(pr, jit=jit)
            with jit_environment(jit):  # ilqr's own lq_feedback_nash calls follow $INTENTDEMO_JIT
                res = solve_ilqr(p_j, z0, params=params, options=cfg.solver.demonstration)
                same = f"; |X, K jit − default| ≤ {_diff((res.X, res.policy.P), (demo.X, demo.policy.P)):.1e}"
                rows.append(measure(f"ilqr_demonstration {name} cold [{'jit' if jit else 'default'}]",
                                    lambda p_j=p_j: solve_ilqr(p_j, z0, params=params,
                                                               options=cfg.solver.demonstration),
                                    None, runs, info="baseline: NLP cold; " + info + (same if jit else "")))
            rows[-1].baseline_s = r_cold.median_s
        rows.append(r_cold)
        rows.append(measure(f"nlp_demonstration {name} warm (iLQR primal-dual)",
                            lambda: solve_nlp(nlp, z0, params=params, init=warm), None,
                            max(3, runs // 3),
                            info="baseline: NLP cold"))
        rows[-1].baseline_s = r_cold.median_s
        # closed loop: the teaching law's feedback evaluation per action, against a full re-plan
        # from a perturbed state (as after a noisy action), warm-started from the plan
        T, law, Z = pr.horizon, demo.policy, demo.X
        z1 = z0.copy()
        z1[:sc.n] += 0.05 * np.random.default_rng(0).standard_normal(sc.n)
        replan = measure(f"closed_loop {name} full re-plan per action (iLQR warm, perturbed x0)",
                         lambda: solve_ilqr(pr, z1, params=params, init=demo,
                                            options=cfg.solver.demonstration), None,
                         max(3, runs // 2))
        row = measure(f"closed_loop {name} per action (feedback law)",
                      lambda: [law(t, Z[t]) for t in range(T)], None, runs * 5)
        row.median_s, row.min_s = row.median_s / T, row.min_s / T
        row.baseline_s = replan.median_s
        row.info = "baseline: a full re-plan per action"
        rows += [row, replan]
    return rows


#: the paper scenarios' configs (H1 at ρ2/ρ1 = 1, the middle of its sweep)
VERIFIED_CONFIGS = (("H1 bimanual", "h1_bimanual_ratio_sweep.yaml", {"rho2": 1.0}),
                    ("H2 lunar lander", "h2_lunar_lander.yaml", {}),
                    ("H3 platooning", "h3_platooning.yaml", {}),
                    ("H4 furniture θ*=0.3", "h4_furniture_theta_0.3.yaml", {}),
                    ("H4 furniture θ*=1.1", "h4_furniture_theta_1.1.yaml", {}))


def _verified_run(config: str, changes: dict) -> dict:
    """The timing block of one run of a paper config (without its sweep block)."""
    import dataclasses as dc

    from intentdemo.experiment.config import load_config
    from intentdemo.experiment.pipeline import run_experiment
    cfg = dc.replace(load_config(config_folder() / config), **changes)
    cfg.sweep = type(cfg.sweep)()
    return run_experiment(cfg, config).timing


def verification_rows(runs: int) -> list[Row]:
    """What the self-verification (intentdemo.verify: convexity, the second-order Nash test, the
    closed-loop checks) costs in a run of each paper scenario: the row is the checks' time, the
    baseline the rest of the same runs (``timing.total_s − timing.verification_s``), so the ratio
    is the fraction the checks add to a run (target ≤ 0.2). ``[warm]``: repeated runs in this
    process (the Functions CasADi caches per process are built); ``[fresh process]``: a new
    Python process per run, as ``intentdemo run`` does (every Function built in the run)."""
    import subprocess
    rows = []
    for label, config, changes in VERIFIED_CONFIGS:
        _verified_run(config, changes)                 # first run: builds and caches
        warm = [_verified_run(config, changes) for _ in range(runs)]
        code = ("import json, sys; from benchmarks.suite import _verified_run; "
                f"print(json.dumps(_verified_run({config!r}, {changes!r})))")
        root = str(Path(__file__).resolve().parent.parent)
        fresh = [json.loads(subprocess.run([sys.executable, "-c", code], capture_output=True,
                                           text=True, check=True, cwd=root).stdout)
                 for _ in range(max(1, runs // 5))]
        for tag, timings in (("warm", warm), ("fresh process", fresh)):
            rows.append(Row(f"verification {label} [{tag}]",
                            statistics.median(t["verification_s"] for t in timings),
                            statistics.median(t["total_s"] - t["verification_s"] for t in timings),
                            len(timings), info="baseline: the rest of the run"))
    return rows


def belief_model_rows(runs: int) -> list[Row]:
    """The θ-gain methods alone, at the converged solve, and the grid family (K = 9) on furniture
    and platooning, each against the game solve with the paper's −P_θ (the gain rows
    interleaved with it; target: the ``implicit`` gain ≤ 1.5× the solve, its GMRES fallback
    ``implicit_gmres`` the before), in the virtual machine and compiled (``[jit]``, against the
    compiled solve)."""
    from intentdemo.experiment.config import load_config
    from intentdemo.experiment.pipeline import build_scenario
    from intentdemo.games.equilibrium import game_problem, solve_game
    from intentdemo.games.sensitivity import theta_gain
    from intentdemo.solvers.problem import SX_TANGENT_SIZE
    rows = []
    for name, config in (("furniture", "h4_furniture_theta_0.3.yaml"), ("platooning", "h3_platooning.yaml")):
        cfg = load_config(config_folder() / config)
        sc = build_scenario(cfg, config)
        pr = game_problem(sc)
        # platooning: ±2σ₀, as configs/belief_models_h3_platooning.yaml (iLQGames cycles near ±3σ₀ from some starts)
        opt = dataclasses.replace(cfg.solver.game, grid_nodes=9, grid_sigmas=2.0 if name == "platooning" else 3.0)

        def solve():
            return solve_game(sc, options=opt, problem=pr)
        base = measure(f"belief game_solve {name} (theta_gain lq)", solve, None, runs,
                       info=f"{solve().result.iterations} iterations")
        rows.append(base)
        exact = dataclasses.replace(opt, theta_gain="implicit")
        rows.append(measure(f"belief game_solve {name} (theta_gain implicit)",
                            lambda: solve_game(sc, options=exact, problem=pr), solve, runs,
                            info="the solve and its exact θ-gain, the public API's default path; "
                                 "baseline: the lq solve"))
        res = solve().result
        fd = theta_gain(pr, res, sc.n, "fd", opt).K
        step = "SX" if pr.n_costs * pr.n ** 4 <= SX_TANGENT_SIZE else "MX"
        for method in ("implicit", "implicit_gmres", "fd"):
            gain = theta_gain(pr, res, sc.n, method, opt)
            what = {"implicit": f"tangent sweep ({step} step)",
                    "implicit_gmres": f"GMRES, {gain.products} products",
                    "fd": f"{gain.products} re-solves"}[method]
            err = np.max(np.abs(gain.K - fd)) / np.max(np.abs(fd))
            rows.append(measure(f"belief theta_gain {name} {method} (the gain alone)",
                                lambda m=method: theta_gain(pr, res, sc.n, m, opt), solve, runs,
                                info=f"{what}; max|K − K_fd|/max|K_fd| = {err:.1e}; "
                                     "baseline: the lq solve"))
        jit = game_problem(sc, jit=True)        # compiled: the first run compiles both gains

        def solve_jit():
            return solve_game(sc, options=opt, problem=jit)
        res_jit = solve_jit().result
        for method in ("implicit", "implicit_gmres"):
            theta_gain(jit, res_jit, sc.n, method, opt)
            rows.append(measure(f"belief theta_gain {name} {method} [jit] (the gain alone)",
                                lambda m=method: theta_gain(jit, res_jit, sc.n, m, opt), solve_jit,
                                runs, info="baseline: the compiled lq solve"))
        rows += family_rows(name, sc, pr, base, {
            "slopes lq, predictor neighbour": dataclasses.replace(opt, theta_gain="lq"),
            "slopes implicit, predictor neighbour (before)": dataclasses.replace(opt, theta_gain="implicit"),
            "slopes implicit, predictor tangent (after)": dataclasses.replace(
                opt, theta_gain="implicit", grid_predictor="tangent"),
            "slopes implicit, predictor tangent, grid_tolerance 0.02": dataclasses.replace(
                opt, theta_gain="implicit", grid_predictor="tangent", grid_tolerance=0.02)}, runs)
    rows += navigation_family_rows(runs)
    return rows


def family_rows(game: str, sc, problem, base: Row, variants: dict, runs: int) -> list[Row]:
    """The learners' grid family (``learner_families``) of every variant of the options, timed
    interleaved with each other and with the lq game solve (the baseline of every row)."""
    from intentdemo.games.equilibrium import solve_game
    from intentdemo.games.family import learner_families
    lq = dataclasses.replace(next(iter(variants.values())), theta_gain="lq", expansion="truth")
    fns = {"solve": lambda: solve_game(sc, options=lq, problem=problem)}
    fns |= {label: (lambda o=dataclasses.replace(o, expansion="grid"): learner_families(sc, o, problem))
            for label, o in variants.items()}
    reports, failed = {}, {}
    for label in variants:
        try:
            reports[label] = fns[label]()[0].report
        except IntentDemoError as err:         # a failed variant is a row that says so
            del fns[label]
            failed[label] = f"failed: {err}"
    times: dict = {label: [] for label in fns}
    for _ in range(max(3, runs // 3)):
        for label, fn in fns.items():
            times[label].append(_time(fn))
    solve = statistics.median(times["solve"])
    rows = []
    for label in variants:
        if label in failed:
            rows.append(Row(f"belief family grid {game} ({label})", float("nan"), solve, 0,
                            failed[label]))
            continue
        rep = reports[label]
        info = (f"{' × '.join(map(str, rep['shape']))} nodes over "
                + " × ".join(f"[{a[0]:.3g}, {a[-1]:.3g}]" for a in rep["axes"])
                + f"; {rep['solves']} solves, {rep['iterations']} iterations"
                + (f"; error estimate {rep['error_estimate']:.2g}" if "error_estimate" in rep else "")
                + f"; baseline: the lq solve, {solve * 1e3:.3g} ms, interleaved (the solve row: {base.median_s * 1e3:.3g} ms)")
        rows.append(Row(f"belief family grid {game} ({label})", statistics.median(times[label]), solve,
                        len(times[label]), info, min(times[label])))
    return rows


def navigation_family_rows(runs: int) -> list[Row]:
    """d = 2: the grid family of the shipped d2_navigation.yaml (3 × 3, exact slopes, tangent
    predictor), the same by neighbour warm starts, and bisected from 2 × 2 to grid_tolerance 0.02,
    each against the navigation game's lq solve (target of issue 24: ≤ 25 solves)."""
    from intentdemo.experiment.config import load_config
    from intentdemo.experiment.pipeline import build_scenario
    from intentdemo.games.equilibrium import game_problem, solve_game
    cfg = load_config(config_folder() / "d2_navigation.yaml")
    sc = build_scenario(cfg, "d2_navigation.yaml")
    pr, opt = game_problem(sc), cfg.solver.game
    lq = dataclasses.replace(opt, theta_gain="lq", expansion="truth")
    solve = lambda: solve_game(sc, options=lq, problem=pr)      # noqa: E731
    base = measure("belief game_solve navigation (theta_gain lq)", solve, None, runs,
                   info=f"{solve().result.iterations} iterations")
    return [base] + family_rows("d=2 navigation", sc, pr, base, {
        "d2_navigation.yaml: slopes implicit, predictor tangent": opt,
        "slopes implicit, predictor neighbour": dataclasses.replace(opt, grid_predictor="neighbour"),
        "from 2 × 2, grid_tolerance 0.02": dataclasses.replace(opt, grid_nodes=2, grid_tolerance=0.02)}, runs)


SWEEP_CONFIG = "h3_platooning_regret"


def sweep_rows(runs: int, baseline: tuple[str, str] | None = None) -> list[Row]:
    """The 100-point H3 regret sweep (configs/h3_platooning_regret.yaml): one point in this
    process compiled (what a local sweep runs by default) against uncompiled; the closed-loop
    simulations of a point (3 models), the buffer-bound step calls against DM calls; and the
    whole ``intentdemo sweep … --workers 2`` (fresh processes, the compile cache warm) against
    ``--set solver.jit=false``, and with ``baseline`` (python, tree: ``--baseline-tree``) against
    that tree's command, both with their default flags, interleaved (few runs: seconds each)."""
    import importlib
    import subprocess

    from intentdemo.experiment import simulate as sim
    from intentdemo.experiment.config import ExperimentConfig, from_dict, load_config
    from intentdemo.experiment.pipeline import demonstrate, prepare, simulate_model, teaching_law
    sweep = importlib.import_module("intentdemo.studies.sweep")
    points = sweep.plan(load_config(SWEEP_CONFIG), SWEEP_CONFIG)
    cycle = iter(points * (4 * runs))
    point = lambda jit: sweep.run_point(next(cycle).config, SWEEP_CONFIG, jit)  # noqa: E731
    rows = [measure("sweep point H3 regret [jit]", lambda: point(True), lambda: point(False), runs,
                    info="baseline: the point uncompiled; a different point each run")]
    cfg = from_dict(ExperimentConfig, points[7].config, SWEEP_CONFIG)
    setup = prepare(cfg, SWEEP_CONFIG)
    law = teaching_law(setup, cfg, demonstrate(setup, cfg, SWEEP_CONFIG), SWEEP_CONFIG)
    loops = lambda: [simulate_model(m, setup, None, law, 0.0, cfg, SWEEP_CONFIG)  # noqa: E731
                     for m in cfg.models]
    bound = sim.StepCalls

    def dm_loops():
        sim.StepCalls = DMStepCalls
        try:
            return loops()
        finally:
            sim.StepCalls = bound
    same = all(np.array_equal(a.x, b.x) and np.array_equal(a.means, b.means)
               for (a, _), (b, _) in zip(loops(), dm_loops()))
    rows.append(measure("closed_loop H3 regret point, 3 models (buffer-bound calls)", loops,
                        dm_loops, runs, info=f"baseline: DM calls; runs identical: {same}"))
    root = str(Path(__file__).resolve().parent.parent)

    def command(*extra, python=sys.executable, tree=root):
        with tempfile.TemporaryDirectory() as out:   # (exit 1: the sweep has 2 invalid points)
            done = subprocess.run([python, "-m", "intentdemo.cli", "sweep", SWEEP_CONFIG,
                                   "--workers", "2", "--out", out, *extra], cwd=tree,
                                  capture_output=True, text=True, env=dict(os.environ, MPLBACKEND="Agg"))
            if not (Path(out) / "sweep_metrics.png").is_file():
                raise IntentDemoError(f"the benchmark sweep failed: {done.stderr[-2000:]}")
    name = f"sweep {SWEEP_CONFIG}, {len(points)} points end to end [default flags]"
    rows.append(measure(name, command, lambda: command("--set", "solver.jit=false"),
                        max(2, runs // 5), info="baseline: --set solver.jit=false; wall time of "
                        "the command"))
    if baseline is not None:
        python, tree = baseline
        rows.append(measure(f"{name} vs {tree_label(tree)}", command,
                            lambda: command(python=python, tree=tree), max(2, runs // 5),
                            info=f"baseline: the command of the tree {tree} (its default flags, "
                            "its code compiled in the same warm cache); wall time"))
    return rows


def tree_label(tree: str) -> str:
    """The short commit of the git tree ``tree`` (its path if it is none)."""
    import subprocess
    done = subprocess.run(["git", "-C", tree, "rev-parse", "--short", "HEAD"], capture_output=True,
                          text=True)
    return done.stdout.strip() or tree


def reproduce_rows(runs: int) -> list[Row]:
    """``intentdemo reproduce --quick`` end to end (a fresh process; wall time), with an empty
    compile cache ($INTENTDEMO_CACHE a new folder: the first run on a fresh machine) against the
    same command with the cache it filled (targets of issue 27: ≤ 60 s at load ≤ 2, ≤ 30 s),
    interleaved: the first cold run fills the warm cache, then warm, cold, … (minutes each, so
    few runs). The info gives the load average (1 min) before and after."""
    import subprocess
    root = str(Path(__file__).resolve().parent.parent)
    load = os.getloadavg()[0]

    def command(cache: str):
        with tempfile.TemporaryDirectory() as out:
            done = subprocess.run([sys.executable, "-m", "intentdemo.cli", "reproduce", "--quick",
                                   "--out", out], cwd=root, capture_output=True, text=True,
                                  env=dict(os.environ, MPLBACKEND="Agg", INTENTDEMO_CACHE=cache))
            if not (Path(out) / "claims.json").is_file():
                raise IntentDemoError(f"the benchmark reproduce failed: {done.stderr[-2000:]}")

    def cold():
        with tempfile.TemporaryDirectory() as cache:
            command(cache)
    with tempfile.TemporaryDirectory() as warm:
        cold_s, warm_s = [_time(lambda: command(warm))], []
        for _ in range(max(1, runs // 5)):
            warm_s.append(_time(lambda: command(warm)))
            cold_s.append(_time(cold))
    return [Row("reproduce --quick, empty compile cache", statistics.median(cold_s),
                statistics.median(warm_s), len(cold_s),
                f"baseline: the same with the compile cache warm ({len(warm_s)} runs, min "
                f"{min(warm_s):.1f} s); load {load:.2f} before, {os.getloadavg()[0]:.2f} after; "
                "wall time", min(cold_s))]


def constant_rows(runs: int) -> list[Row]:
    """Building a sweep's Functions when only numbers change: platooning at four guidance weights
    and ρ2 values, each point's game and demonstration maps (the ones the solvers call), with
    the numbers as constants κ (one structure for all points) against the same numbers written
    into the expressions (``inlined``: one structure per point, what a sweep built before
    constants); default, and compiled into an empty cache (wall and compiler CPU)."""
    from intentdemo.games.belief_system import BeliefSystem
    from intentdemo.games.equilibrium import game_problem
    maps = ("_rollout_eval", "_backward_eval", "_costs_eval"), ("_lq_eval", "_rollout_eval", "_costs_eval")
    points = [load_scenario("platooning", {"guidance_weight": w}) for w in (5.0, 10.0, 15.0, 20.0)]

    def build(inlined: bool, jit: bool):
        clear_shared_maps()
        for sc, rho2 in zip(points, (0.5, 1.0, 2.0, 4.0)):
            for pr, names in zip((game_problem(sc, jit=jit), BeliefSystem(sc, 1.0, rho2, jit=jit).problem), maps):
                pr = pr.inlined() if inlined else pr
                for name in names:
                    getattr(pr, name)
    what = f"{len(points)} points' game + demonstration maps"
    rows = [measure(f"sweep build, constants [default] ({what})", lambda: build(False, False),
                    lambda: build(True, False), max(3, runs // 3),
                    info="baseline: the numbers inlined (a structure per point)")]
    timed = {}
    for inlined in (False, True):
        with empty_cache():
            timed[inlined] = timed_compile(lambda i=inlined: build(i, True))
    (wall, cpu), (wall_in, cpu_in) = timed[False], timed[True]
    rows.append(Row(f"sweep build, constants [jit, cold compile] ({what})", wall, wall_in, 1,
                    f"compiler CPU {cpu:.1f} s vs {cpu_in:.1f} s inlined (baseline: the numbers "
                    "inlined, compiled per point)"))
    return rows


def constrained_rows(runs: int) -> list[Row]:
    """The shipped intersection with hard constraints (two cars and a pedestrian: n = 14 + θ,
    m = 6, T = 40; :mod:`.constrained_intersection`), cold solves
    (from zero controls, maps compiled and cached) by the augmented-Lagrangian iLQGames; the
    baseline is the unconstrained solve of the same game (which drives the cars into each
    other). The reference C++ solver's own three-player intersection (issue 23, measured when
    the first release was benchmarked) stops at its 100-iterate budget after ≈ 0.21 s with a
    constraint violation of 2.45. The best-response gains are those of
    :func:`~intentdemo.solvers.nash_check.constrained_gains` started at each player's own
    multipliers and penalties (local) and at zero multipliers (which may end at another local
    minimum)."""
    rows = []
    for jit in (False, True):
        problem, x0 = intersection(jit=jit)
        free = dataclasses.replace(problem, constraints=())
        options = ConstrainedGameOptions(**INTERSECTION_OPTIONS)
        res = solve_constrained_ilqgames(problem, x0, options=options)
        local = constrained_gains(problem, res.policy, x0, multipliers=res.multipliers,
                                  penalties=res.penalties)
        search = constrained_gains(problem, res.policy, x0)
        worst = max(res.constraints, key=lambda c: c.max_violation).name
        info = (f"{res.status}, {res.outer_iterations} outer / {res.iterations} inner it, "
                f"largest violation {res.max_violation:.1e} ('{worst}'), constrained "
                "best-response gains " + "/".join(f"{g.relative_gain:.1e}" for g in local.gains)
                + " (from the players' multipliers), "
                + "/".join(f"{g.relative_gain:.1e}" for g in search.gains)
                + " (from zero multipliers); baseline: the unconstrained solve (it collides)")
        rows.append(measure(f"constrained_ilqgames intersection 3p n=14+1 T=40 cold "
                            f"[{'jit' if jit else 'default'}]",
                            lambda p=problem, x=x0, o=options: solve_constrained_ilqgames(p, x, options=o),
                            lambda p=free, x=x0: solve_ilqgames(p, x),
                            runs if jit else max(3, runs // 3), info=info))
    return rows


def print_table(rows: list[Row]) -> None:
    if not rows:
        print("no benchmark selected")
        return
    w = max(len(r.name) for r in rows)
    print(f"{'benchmark':<{w}}  {'median':>11}  {'min':>11}  {'baseline':>11}  {'ratio':>8}  "
          f"{'× C++':>6}  {'runs':>4}  info")
    ms = lambda t: "-" if t is None else f"{t * 1e3:9.3f}ms"  # noqa: E731
    for r in rows:
        ratio = "-" if r.ratio is None else f"{r.ratio:8.4f}"
        cpp = "-" if r.cpp_ratio is None else f"{r.cpp_ratio:6.3f}"
        print(f"{r.name:<{w}}  {ms(r.median_s):>11}  {ms(r.min_s):>11}  {ms(r.baseline_s):>11}  "
              f"{ratio:>8}  {cpp:>6}  {r.runs:>4}  {r.info}")
    if any(r.cpp_s is not None for r in rows):
        print(f"× C++: against the reference C++ iLQGames estimated as {CPP_PER_NUMPY} × the numpy "
              "baseline of the same row (the C++ build is not run here)")


def add_arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--json", help="also write the rows as JSON to this file")
    ap.add_argument("--quick", action="store_true", help="fewer runs (rough numbers)")
    ap.add_argument("--only", help="run only the groups whose name contains this "
                                   "(lq, unicycle, unicycle_open_loop, build, demonstration, "
                                   "verification, scaling, belief, sweep, reproduce, constants, "
                                   "constrained)")
    ap.add_argument("--baseline-tree", metavar="DIR",
                    help="another git tree of intentdemo (e.g. a worktree of an earlier commit): "
                         "the sweep group also times its sweep command, interleaved")
    ap.add_argument("--baseline-python", metavar="PYTHON",
                    help="the Python that runs --baseline-tree's command (default this one)")


def run(args: argparse.Namespace) -> int:
    runs = 5 if args.quick else 15
    uni = Unicycle()
    baseline = None if args.baseline_tree is None else (
        args.baseline_python or sys.executable, str(Path(args.baseline_tree).resolve()))
    groups = {"lq": lambda: lq_rows(runs, uni), "unicycle": lambda: unicycle_rows(runs, uni),
              "unicycle_open_loop": lambda: open_loop_rows(runs, uni),
              "build": lambda: build_rows(uni), "demonstration": lambda: demonstration_rows(runs),
              "verification": lambda: verification_rows(runs),
              "scaling": lambda: scaling_rows(runs, uni, range(2, 6 if args.quick else 7)),
              "belief": lambda: belief_model_rows(runs),
              "sweep": lambda: sweep_rows(runs, baseline), "reproduce": lambda: reproduce_rows(runs),
              "constants": lambda: constant_rows(runs),
              "constrained": lambda: constrained_rows(runs)}
    rows, load = [], os.getloadavg()
    for name, group in groups.items():
        if args.only and args.only not in name:
            continue
        print(f"  running {name} rows ...", file=sys.stderr, flush=True)
        rows += group()
    print(f"load average (1 min) {load[0]:.2f} before, {os.getloadavg()[0]:.2f} after; "
          f"{os.cpu_count()} cores")
    print_table(rows)
    if args.json:
        Path(args.json).write_text(json.dumps([r.to_dict() for r in rows], indent=1))
        print(f"wrote {args.json}")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m intentdemo.benchmarks", description=__doc__.split("\n")[0])
    add_arguments(ap)
    return run(ap.parse_args(argv))
