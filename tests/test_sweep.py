"""Sweeps: planning and its errors, points = ordinary runs, failures, progress, kill and resume."""

import io
import json
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

from intentdemo.cli import main
from intentdemo.experiment.config import ExperimentConfig, SweepConfig, from_dict, load_config
from intentdemo.io.errors import ConfigError, IntentDemoError, ScenarioError
from intentdemo.io.resources import RecentCache
from intentdemo.experiment.pipeline import run_experiment
from intentdemo.io.sweep_table import read_table
from intentdemo.studies.sweep import TIMING_COLUMNS, plan, run_sweep

from conftest import REPO

FLAKY = '''
from pathlib import Path
import casadi as ca
from intentdemo import GradientMLE, ScenarioBuilder
PARAMETERS = {"fail": 0, "goal": [1.0], "marker": ""}
def build(p):
    designed_failure = p["fail"] and Path(p["marker"]).exists()   # NaN dynamics: fails at solve time
    sc = ScenarioBuilder("flaky", dt=0.1, horizon=6)
    x, = sc.state("x")
    th, = sc.intent("goal")
    a, = sc.player("a", "u")
    b, = sc.player("b", "u", estimator=GradientMLE(0.1, [0.0]))
    sc.continuous_dynamics([a + b + (ca.sqrt(-1 - x ** 2) if designed_failure else 0)], method="euler")
    sc.cost("a", stage=(x - th) ** 2 + a ** 2, terminal=(x - th) ** 2)
    sc.cost("b", stage=(x - th) ** 2 + b ** 2)
    return sc.build(x0=[0.0], theta=p["goal"])
'''


def bimanual(**sweep):
    return ExperimentConfig(scenario="bimanual", rho1=2.0, plots=False, sweep=SweepConfig(**sweep))


def test_plan_grid_ratio_wrapping_and_seeded_draws():
    cfg = bimanual(grid={"ratio": [0.5, 4], "parameters.theta": [-0.1, -0.15]}, samples=3, seed=7,
                   uniform={"parameters.x0": [[-0.5, -0.1, 0.3, -0.1], [-0.3, 0.1, 0.5, 0.1]],
                            "parameters.mle_step": [0.01, 0.02], "parameters.handle_x": [0.01, 0.02]})
    points = plan(cfg, "test")
    assert len(points) == 2 * 2 * 3 and [p.index for p in points] == list(range(12))
    assert len({p.id for p in points}) == 12
    p = points[4]                                   # ratio 0.5, θ* = −0.15, draw 1
    assert p.values["ratio"] == 0.5 and p.config["rho2"] == 0.5 * 2.0
    assert p.config["parameters"]["theta"] == [-0.15]             # scalar wrapped
    x0 = np.array(p.config["parameters"]["x0"])
    assert np.all(x0 >= [-0.5, -0.1, 0.3, -0.1]) and np.all(x0 <= [-0.3, 0.1, 0.5, 0.1])
    params = p.config["parameters"]
    assert 0.01 <= params["mle_step"] <= 0.02 and isinstance(params["mle_step"], float)
    assert params["mle_step"] != params["handle_x"]              # independent draws per key
    again = plan(cfg, "test")
    assert [q.config for q in again] == [q.config for q in points]      # reproducible
    assert points[1].config["parameters"]["x0"] == points[4].config["parameters"]["x0"]  # draw k shared
    assert points[0].config["parameters"]["x0"] != points[1].config["parameters"]["x0"]
    assert all(q.config["sweep"]["grid"] == {} for q in points)        # points are plain runs


@pytest.mark.parametrize("sweep, message", [
    (dict(grid={"rho3": [1]}), "'rho3' is not a config key"),
    (dict(grid={"noise": [1]}), "is a block"),
    (dict(grid={"theta_schedule": [[]]}), "cannot be swept"),
    (dict(grid={"ratio": [1], "rho2": [1]}), "set twice"),
    (dict(grid={"rho2": []}), "'sweep.grid.rho2' has no values"),
    (dict(grid={"noise.seed": [0.5]}), "noise.seed"),
    (dict(grid={"parameters.horizon": [2.5]}), "key 'parameters.horizon': expected an integer"),
    (dict(grid={"parameters.nope": [1]}), "unknown scenario parameter 'nope'"),
    (dict(grid={"ratio": [1]}, path_states=["p9x"]), "unknown states ['p9x']"),
    (dict(grid={"noise.sigma.middle": [0.1]}), "'noise.sigma.middle': no such player"),
    (dict(samples=2), "go together"),
    (dict(samples=1, uniform={"rho1": [2, 1]}), "low ≤ high"),
])
def test_plan_errors_name_the_key(sweep, message):
    with pytest.raises((ConfigError, ScenarioError)) as err:
        plan(bimanual(**sweep), "cfg.yaml")
    assert message in str(err.value) and "cfg.yaml" in str(err.value)


def test_sweep_rows_are_ordinary_runs_and_progress_is_reported(tmp_path):
    cfg = bimanual(grid={"ratio": [0.5, 4.0], "noise.seed": [0, 1]}, path_states=["p1x", "p1y"])
    cfg.noise.sigma = {"left": 0.02}
    stream = io.StringIO()
    report = run_sweep(cfg, tmp_path, workers=2, progress_stream=stream)
    assert (report.points, report.computed, report.resumed, report.failed) == (4, 4, 0, [])
    assert "4/4 points" in stream.getvalue() and "ETA" in stream.getvalue()
    rows = read_table(report.table)
    assert len(rows) == 4 * 3 and {r["model"] for r in rows} == {"active", "passive", "complete"}
    point = plan(cfg, "t")[3]                                       # ratio 4, seed 1
    res = run_experiment(from_dict(ExperimentConfig, point.config, "t"))
    for model, m in res.metrics.items():
        row = next(r for r in rows if r["point"] == "3" and r["model"] == model)
        assert row["ratio"] == "4.0" and row["noise.seed"] == "1"
        assert float(row["cost.left"]) == m["total_cost"]["left"]          # bit-identical
        assert float(row["regret.right"]) == m["regret"]["right"]
        steps = m["estimates"]["right"]["steps_to_reach"][0]
        assert row["steps_to_reach.right"] == ("" if steps is None else str(steps))
        x = res.runs[model].x[:, :2] - res.runs["passive"].x[:, :2]
        assert np.isclose(float(row["path_deviation"]), np.linalg.norm(x, axis=1).max(), rtol=1e-12)
        assert float(row["action_time_p99_ms"]) >= float(row["action_time_median_ms"]) > 0
    saved = json.loads((tmp_path / "points" / f"{point.id}.json").read_text())
    assert saved["sweep"]["values"] == {"ratio": 4.0, "noise.seed": 1}
    assert saved["config"]["rho2"] == 8.0
    for key in ("total_cost", "regret", "estimates"):
        assert saved["metrics"]["active"][key] == json.loads(json.dumps(res.metrics["active"][key]))
    assert "ratio" in (tmp_path / "summary.txt").read_text()
    again = run_sweep(cfg, tmp_path, workers=1, progress_stream=io.StringIO())
    assert (again.computed, again.resumed) == (0, 4)
    strip = lambda rs: [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rs]  # noqa: E731
    assert strip(read_table(again.table)) == strip(rows)


def test_failed_point_is_recorded_others_finish_and_it_is_retried(tmp_path):
    (tmp_path / "flaky.py").write_text(FLAKY)
    marker = tmp_path / "fail-now"
    marker.touch()
    cfg = ExperimentConfig(scenario=str(tmp_path / "flaky.py"), rho2=1.0, parameters={"marker": str(marker)},
                           sweep=SweepConfig(grid={"parameters.fail": [0, 1, 0]}))
    out = tmp_path / "out"
    report = run_sweep(cfg, out, workers=2, progress_stream=io.StringIO())
    assert len(report.failed) == 1 and report.failed[0][0] == 1
    assert ("SolverError: config: sweep point 1 (parameters.fail=1): flaky_game: the initial rollout "
            "is not finite") in report.failed[0][1]       # the game's error names the point (issue 28)
    errors = list((out / "points").glob("*.error.json"))
    assert len(errors) == 1 and "SolverError" in json.loads(errors[0].read_text())["traceback"]
    rows = read_table(report.table)
    assert [r["status"] for r in rows if r["point"] == "1"] == ["failed"]
    assert sum(r["status"] == "ok" for r in rows) == 2 * 3
    assert (out / "sweep_metrics.png").is_file() and (out / "sweep_estimate_error.png").is_file()
    marker.unlink()                                   # the cause is gone: only the failed point reruns
    again = run_sweep(cfg, out, workers=1, progress_stream=io.StringIO())
    assert (again.computed, again.resumed, again.failed) == (1, 2, [])
    assert not list((out / "points").glob("*.error.json"))


def test_killed_sweep_resumes_with_only_the_missing_points(tmp_path):
    cfg_path = tmp_path / "sweep.yaml"
    cfg_path.write_text(yaml.safe_dump({
        "scenario": "bimanual", "models": ["active", "passive"], "plots": False,
        "noise": {"sigma": {"left": 0.02}},
        "sweep": {"grid": {"ratio": [0.5, 2.0], "noise.seed": list(range(20))}}}))
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "intentdemo.cli", "sweep", str(cfg_path), "--out", str(out),
                             "--workers", "1"], start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 60
    while len(list((out / "points").glob("*.json"))) < 8 and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)               # the CLI and its pool workers (its own group)
    proc.wait()
    before = {p.name: p.stat().st_mtime_ns for p in (out / "points").glob("*.json")}
    assert 8 <= len(before) < 40, "the sweep must be killed half way"
    report = run_sweep(load_config(cfg_path), out, workers=2, progress_stream=io.StringIO())
    assert (report.points, report.resumed, report.computed) == (40, len(before), 40 - len(before))
    assert {p.name: p.stat().st_mtime_ns for p in (out / "points").glob("*.json") if p.name in before} == before
    names = {p.name for p in (out / "points").glob("*.json")}
    assert len(names) == 40 and not report.failed
    rows = read_table(report.table)
    assert len(rows) == 80 and all(r["status"] == "ok" for r in rows)


def test_cli_sweep_and_run_refuse_the_wrong_kind_of_config(tmp_path, capsys):
    cfg = REPO / "configs" / "h1_bimanual_ratio_sweep.yaml"
    assert main(["run", str(cfg), "--out", str(tmp_path)]) == 2
    assert "intentdemo sweep" in capsys.readouterr().err
    assert main(["sweep", str(REPO / "configs" / "h2_lunar_lander.yaml"), "--out", str(tmp_path)]) == 2
    assert "no 'sweep' block" in capsys.readouterr().err
    assert main(["sweep", str(cfg), "--out", str(tmp_path), "--workers", "0"]) == 2
    assert "--workers must be ≥ 1" in capsys.readouterr().err


def test_scheduler_without_distributed_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)            # import distributed fails
    with pytest.raises(IntentDemoError, match=r"pip install 'intentdemo\[dask\]'"):
        run_sweep(bimanual(grid={"ratio": [1.0]}), tmp_path, scheduler="tcp://127.0.0.1:1",
                  progress_stream=io.StringIO())


def test_sweep_compiles_unless_told_not_to_with_the_same_rows(tmp_path, monkeypatch):
    """An unset ``solver.jit`` compiles a local sweep in the background (the C cache fills; here
    every map counts as hot at once), ``solver.jit: false`` does not; both give the same rows; a
    compiler that fails leaves every point computed."""
    from intentdemo.solvers import compiled
    monkeypatch.setattr(compiled, "CHECK_SECONDS", 0.0)       # the pool's workers inherit these
    monkeypatch.setattr(compiled, "COMPILE_SHARE", 0.0)
    monkeypatch.delenv("INTENTDEMO_JIT", raising=False)
    (tmp_path / "flaky.py").write_text(FLAKY)
    cfg = ExperimentConfig(scenario=str(tmp_path / "flaky.py"), rho2=1.0, plots=False,
                           sweep=SweepConfig(grid={"parameters.goal": [0.5, 1.0, 1.5]}))
    strip = lambda rs: [{k: v for k, v in r.items() if k not in TIMING_COLUMNS + ("id",)}  # noqa: E731
                        for r in rs]                     # (the id hashes solver.jit too)
    rows = {}
    for name, jit, cc in [("auto", None, "gcc"), ("off", False, "gcc"), ("broken", None, "false")]:
        if shutil.which("gcc") is None and cc == "gcc":
            continue
        monkeypatch.setenv("INTENTDEMO_CACHE", str(tmp_path / f"cache-{name}"))
        monkeypatch.setenv("CC", cc)
        cfg.solver.jit = jit
        report = run_sweep(cfg, tmp_path / name, workers=2, progress_stream=io.StringIO())
        assert report.failed == [] and report.computed == 3
        rows[name] = strip(read_table(report.table))
        cache = tmp_path / f"cache-{name}"
        for _ in range(600 if name == "auto" else 0):   # the compiles land after the sweep, maybe
            if any(cache.glob("*.so")):
                break
            time.sleep(0.1)
        assert any(cache.glob("*.so")) == (name == "auto"), name
    for name, r in rows.items():
        for a, b in zip(r, rows["broken"], strict=True):
            assert a == b, (name, {k: (v, b.get(k)) for k, v in a.items() if v != b.get(k)})


def test_a_worker_builds_each_scenario_structure_once_with_the_same_results(monkeypatch):
    """Points that differ in numbers outside the expressions (here x₀ and θ*): the plan's
    numbers let a worker skip the scenario build after the first of a structure (a
    structural parameter, the horizon, builds anew), and every result equals a run that builds
    its own scenario, bit for bit."""
    from intentdemo.model import scenario as model
    from intentdemo.studies.sweep import run_point
    cfg = bimanual(grid={"parameters.theta": [-0.1, -0.15, -0.2],
                         "parameters.horizon": [30, 20]})
    points = plan(cfg, "t")
    module = model.scenario_module("bimanual")
    builds = []
    real_build = module.build
    monkeypatch.setattr(module, "build", lambda p: builds.append(p["horizon"]) or real_build(p))
    monkeypatch.setattr(model, "_shared", RecentCache(model.SHARED_SCENARIOS))  # a fresh "worker"
    shared = [run_point(p.config, p.where, False, p.numbers) for p in points]
    assert sorted(builds) == [20, 30]                         # one build per structure
    builds.clear()
    own = []
    for p in points:                  # each its own build, shared with nothing
        monkeypatch.setattr(model, "_shared", RecentCache(model.SHARED_SCENARIOS))
        own.append(run_point(p.config, p.where, False))
    assert len(builds) == len(points)

    def untimed(value):
        if isinstance(value, dict):
            return {k: untimed(v) for k, v in value.items() if "time" not in k}
        return value
    for a, b in zip(shared, own, strict=True):
        assert a["ok"] and b["ok"]
        ra, rb = a["result"], b["result"]
        assert untimed(ra["metrics"]) == untimed(rb["metrics"])
        for key in ("models", "solver", "scenario", "diagnostics", "valid"):
            assert untimed(ra[key]) == untimed(rb[key]), key
