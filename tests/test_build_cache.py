"""The compile cache: files land atomically, one process compiles a source while the others wait
for it, a compile outlives its process, and maps compiled in the background switch to compiled
code (only once used enough) with the interpreted results bit for bit."""

import os
import shutil
import subprocess
import sys
import textwrap
import threading
import time

import casadi as ca
import numpy as np
import pytest

from intentdemo import SolverError
from intentdemo.io import build_cache
from intentdemo.solvers import compiled
from intentdemo.solvers.compiled import BACKGROUND, Evaluator, function_plan
from intentdemo.solvers.ilqgames import ILQGamesOptions, solve_ilqgames
from intentdemo.solvers.problem import ILQProblem, clear_shared_maps

needs_cc = pytest.mark.skipif(shutil.which("gcc") is None, reason="no C compiler")


def slow_compiler(folder, seconds: float):
    """A $CC that logs each run (its target) and takes ``seconds`` longer than gcc."""
    log, cc = folder / "cc.log", folder / "slow-cc"
    cc.write_text(f'#!/bin/sh\nfor a; do [ "$prev" = -o ] && t=$a; prev=$a; done\n'
                  f'echo "$t" >> {log}\nsleep {seconds}\nexec gcc "$@"\n')
    cc.chmod(0o755)
    return cc, log


def probe(name="cache_lock_probe"):
    x = ca.SX.sym("x", 3)
    return ca.Function(name, [x], [ca.sin(x) * ca.exp(x[::-1]) + 2])


SCRIPT = textwrap.dedent("""
    import sys, casadi as ca, numpy as np
    from intentdemo.solvers.compiled import compile_function
    x = ca.SX.sym("x", 3)
    f = ca.Function("cache_lock_probe", [x], [ca.sin(x) * ca.exp(x[::-1]) + 2])
    v = np.array([0.1, 0.2, 0.3])
    assert np.array_equal(compile_function(f)(v).full(), f(v).full())
    print("ok")
""")


@needs_cc
def test_two_processes_compile_one_source_once(tmp_path):
    """Two processes wanting the same library at once: one compiles it, the other waits for the
    file (the slow compiler would have run twice before the lock)."""
    cc, log = slow_compiler(tmp_path, 1.5)
    env = dict(os.environ, INTENTDEMO_CACHE=str(tmp_path / "cache"), CC=str(cc))
    procs = [subprocess.Popen([sys.executable, "-c", SCRIPT], env=env, stdout=subprocess.PIPE,
                              text=True) for _ in range(2)]
    outs = [p.communicate(timeout=120)[0] for p in procs]
    assert [p.returncode for p in procs] == [0, 0] and all(o.strip() == "ok" for o in outs)
    assert len(log.read_text().split()) == 1                     # one compiler run, not two
    assert len(list((tmp_path / "cache").glob("cache_lock_probe_*.so"))) == 1
    assert not list((tmp_path / "cache" / "tmp").iterdir())      # no temporary file left


@needs_cc
def test_a_compile_lands_after_its_process_has_exited(tmp_path):
    """A background compile whose process exits (os._exit, as a pool worker does) still lands
    its library, atomically (the cache holds the whole file or none)."""
    cc, log = slow_compiler(tmp_path, 1.0)
    cache = tmp_path / "cache"
    script = textwrap.dedent("""
        import os, sys, time, casadi as ca
        from intentdemo.io.build_cache import in_background
        from intentdemo.solvers.compiled import function_plan
        x = ca.SX.sym("x", 3)
        f = ca.Function("cache_lock_probe", [x], [ca.sin(x) * ca.exp(x[::-1]) + 2])
        plan = function_plan(f)
        in_background("probe", plan.build)
        while not os.path.exists(sys.argv[1]):       # the compiler has started
            time.sleep(0.01)
        os._exit(0)
    """)
    env = dict(os.environ, INTENTDEMO_CACHE=str(cache), CC=str(cc))
    subprocess.run([sys.executable, "-c", script, str(log)], env=env, check=True, timeout=60)
    assert not list(cache.glob("cache_lock_probe_*.so"))          # still compiling
    for _ in range(200):
        if list(cache.glob("cache_lock_probe_*.so")):
            break
        time.sleep(0.05)
    libs = list(cache.glob("cache_lock_probe_*.so"))
    assert len(libs) == 1 and len(log.read_text().split()) == 1
    f, v = probe(), np.array([0.3, -0.2, 0.5])
    assert np.array_equal(ca.external("cache_lock_probe", str(libs[0]))(v).full(), f(v).full())


@needs_cc
def test_a_waiting_process_compiles_what_the_other_left_unfinished(tmp_path, monkeypatch):
    """The lock is released without the file (the compiling process died): the waiter
    compiles it itself."""
    monkeypatch.setenv("INTENTDEMO_CACHE", str(tmp_path))
    plan = function_plan(probe())
    held = build_cache._lock(plan.library)                         # "another process" compiles
    done = threading.Event()
    waiter = threading.Thread(target=lambda: (plan.build(), done.set()))
    waiter.start()
    time.sleep(0.3)
    assert not done.is_set() and not plan.ready()                # it waits for the lock
    build_cache._release(held)                                   # ... which dies, fileless
    waiter.join(60)
    assert done.is_set() and plan.ready()


@needs_cc
def test_compiler_errors_are_reported_with_the_message(tmp_path, monkeypatch):
    monkeypatch.setenv("INTENTDEMO_CACHE", str(tmp_path))
    job = build_cache.Job("broken_unit", "int f( {", tmp_path / "broken_unit.o", ("-c",))
    with pytest.raises(SolverError, match="(?s)compiling broken_unit with gcc failed:.*error"):
        build_cache.run_jobs([job])
    assert not job.target.exists()


def quadratic_game(jit, horizon=30):
    """A 2-player nonlinear game (sin in the dynamics, cross terms in the costs)."""
    x, u = ca.SX.sym("x", 3), ca.SX.sym("u", 3)
    x_next = ca.vertcat(x[0] + 0.1 * ca.sin(x[1]) + 0.1 * u[0], x[1] + 0.1 * x[2] + 0.05 * u[1],
                        x[2] + 0.1 * u[2] - 0.02 * x[0] ** 2)
    c1 = ca.sumsqr(x - 1) + ca.sumsqr(u[:2]) + 0.1 * x[0] * u[0]
    c2 = (x[2] + 1) ** 2 + 2 * u[2] ** 2 + 0.3 * u[0] * u[2] + 0.1 * x[1] ** 2
    return ILQProblem(x, u, ca.SX(0, 1), x_next, [c1, c2], [ca.sumsqr(x), x[2] ** 2], [2, 1],
                      horizon, name="background_probe", jit=jit)


@needs_cc
def test_background_maps_switch_to_compiled_code_with_the_same_results(tmp_path, monkeypatch):
    """jit=BACKGROUND: the solve runs interpreted, compiles its hot maps beside it and switches
    (bound calls of a running solve too); every solve equals the interpreted one bit for bit,
    before, during and after the switch."""
    monkeypatch.setenv("INTENTDEMO_CACHE", str(tmp_path))
    monkeypatch.setattr(compiled, "CHECK_SECONDS", 0.0)          # hot at once
    monkeypatch.setattr(compiled, "COMPILE_SHARE", 0.0)
    build_cache.forget_background()
    clear_shared_maps()
    x0, options = np.array([0.5, -0.3, 0.2]), ILQGamesOptions(max_iterations=200, tolerance=1e-9)
    ref = solve_ilqgames(quadratic_game(False), x0, options=options)
    pr = quadratic_game(BACKGROUND)
    first = solve_ilqgames(pr, x0, options=options)              # interpreted, compiling
    backward = pr._backward_eval
    assert backward.wait_compiled(120) and pr._rollout_eval.wait_compiled(120)
    assert not backward.compiling and backward.function.is_a("External")
    later = solve_ilqgames(pr, x0, options=options)              # compiled
    clear_shared_maps()          # new maps: the first call interpreted, then the cache's library
    pr = quadratic_game(BACKGROUND)
    switched = solve_ilqgames(pr, x0, options=options)           # switches within the solve
    assert not pr._backward_eval.compiling and not pr._rollout_eval.compiling
    for res in (first, later, switched):
        assert res.converged and res.iterations == ref.iterations > 3
        assert np.array_equal(res.X, ref.X) and np.array_equal(res.policy.P, ref.policy.P)
    clear_shared_maps()


@needs_cc
def test_a_map_used_little_compiles_nothing(tmp_path, monkeypatch):
    """Below CHECK_SECONDS of interpreted time a map neither generates C nor compiles; above it
    (a large compile share) it looks in the cache but does not compile yet; a library already
    in the cache is loaded as soon as the map is hot."""
    monkeypatch.setenv("INTENTDEMO_CACHE", str(tmp_path))
    f, v, out = probe("little_probe"), np.array([0.1, 0.2, 0.3]), np.empty(3)
    planned = []
    ev = Evaluator(f, compiled=lambda: planned.append(1) or function_plan(f))
    ev([v], [out])
    assert ev.compiling and not planned and not any(tmp_path.iterdir())
    monkeypatch.setattr(compiled, "CHECK_SECONDS", 0.0)
    monkeypatch.setattr(compiled, "COMPILE_SHARE", 1e9)
    ev = Evaluator(f, compiled=lambda: planned.append(1) or function_plan(f))
    call = ev.bind([v], [out])
    for _ in range(5):
        call()
    assert planned == [1] and ev.compiling and ev._tier.pending is None
    assert not list(tmp_path.glob("*.so"))
    compiled.compile_function(f)                                 # now it is in the cache
    ev = Evaluator(f, compiled=lambda: function_plan(f))
    call = ev.bind([v], [out])
    call()
    assert not ev.compiling and ev.function.is_a("External")
    call()
    assert np.array_equal(out, f(v).full().ravel())
