"""Bad input stops before any solve with a message naming the file and the key; a run writes
results.json in the documented format; a failed solve exits non-zero and writes no results."""

import json
import subprocess
import sys

import casadi as ca
import pytest

from intentdemo import ConfigError, ScenarioBuilder, ScenarioError
from intentdemo.cli import main
from intentdemo.experiment.config import load_config

from conftest import BROKEN_GAME, REPO


def write(tmp_path, text, name="cfg.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize("text,match", [
    ("scenario: lunar_lander\nrho3: 1\n", r"cfg.yaml: unknown key 'rho3'"),
    ("scenario: lunar_lander\nsolver: {game: {max_iter: 3}}\n", r"unknown key 'solver.game.max_iter'"),
    ("scenario: lunar_lander\nrho2: fast\n", r"key 'rho2': expected a number"),
    ("scenario: lunar_lander\nmodels: [active, clever]\n", r"key 'models': unknown model 'clever'"),
    ("scenario: lunar_lander\nsolver: {game: {max_iterations: 2.5}}\n",
     r"key 'solver.game.max_iterations': expected an integer"),
    ("rho1: 1\n", r"key 'scenario' is required"),
])
def test_config_errors_name_file_and_key(tmp_path, text, match):
    with pytest.raises(ConfigError, match=match):
        load_config(write(tmp_path, text))


@pytest.mark.parametrize("text,match", [
    ("scenario: moon_base\n", r"unknown scenario 'moon_base' \(shipped: .*lunar_lander"),
    ("scenario: lunar_lander\nparameters: {gravty: 1}\n", r"unknown scenario parameter 'gravty'"),
    ("scenario: lunar_lander\nparameters: {x0: [0, 1]}\n", r"key 'parameters.x0': expected a list of 4 entries"),
    ("scenario: lunar_lander\ntheta_schedule: [{t: 0, theta: [1, 2]}]\n",
     r"theta_schedule\[0\]'.*2 entries, the scenario's θ has 1"),
    ("scenario: lunar_lander\ntheta_schedule: [{t: 99, theta: [1]}]\n", r"outside the horizon"),
    ("scenario: lunar_lander\nnoise: {sigma: {pilot: 0.1}}\n", r"'noise.sigma.pilot': no such player"),
])
def test_run_stops_before_solving_on_bad_scenario_input(tmp_path, capsys, text, match):
    cfg = write(tmp_path, text)
    assert main(["run", str(cfg), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert str(cfg) in err
    assert __import__("re").search(match, err), err
    assert not (tmp_path / "out" / "results.json").exists()


def test_failed_solve_exits_nonzero_without_results(tmp_path, capsys):
    """A solver that breaks down: error.txt, no results (a game that does not converge is an
    invalid result instead: tests/test_escape.py)."""
    write(tmp_path, BROKEN_GAME, "broken.py")
    cfg = write(tmp_path, "scenario: broken.py\n")
    assert main(["run", str(cfg), "--out", str(tmp_path / "out")]) == 1
    assert "the initial rollout is not finite" in capsys.readouterr().err
    assert not (tmp_path / "out" / "results.json").exists()
    assert "the initial rollout is not finite" in (tmp_path / "out" / "error.txt").read_text()


def test_h2_run_writes_results_and_plots(tmp_path):
    out = tmp_path / "h2"
    proc = subprocess.run([sys.executable, "-m", "intentdemo.cli", "run",
                           str(REPO / "configs" / "h2_lunar_lander.yaml"), "--out", str(out)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    data = json.loads((out / "results.json").read_text())
    assert {"scenario", "config", "provenance", "models", "metrics"} <= set(data)
    T = data["scenario"]["horizon"]
    for model in ("active", "passive", "complete"):
        run = data["models"][model]
        assert len(run["t"]) == T + 1 and len(run["x"]) == T + 1 and len(run["x"][0]) == 4
        assert len(run["u"]["human"]) == T and len(run["u"]["autopilot"][0]) == 2
        assert len(run["estimate"]["autopilot"]["mean"]) == T + 1 and run["estimate"]["autopilot"]["cov"] is None
        assert len(run["theta_true"]) == T + 1 and run["theta_true"][25] == [50.0]
        assert len(run["stage_cost"]["human"]) == T + 1
        assert abs(sum(run["stage_cost"]["autopilot"]) - run["total_cost"]["autopilot"]) < 1e-6
        assert len(run["action_time_s"]) == T and run["solve_time_s"] >= 0
    for png in ("estimates.png", "trajectory.png", "costs.png"):
        assert (out / png).stat().st_size > 1000
    assert "active" in proc.stdout and "passive" in proc.stdout


def test_scenario_builder_rejects_bad_declarations():
    sc = ScenarioBuilder("bad", dt=0.1, horizon=5)
    x, = sc.state("x")
    th, = sc.intent("th")
    u1, = sc.player("a", "u")
    with pytest.raises(ScenarioError, match="dynamics may not depend on θ"):
        sc.discrete_dynamics([x + u1 * th])
    with pytest.raises(ScenarioError, match="stage cost of player 'a' has shape"):
        sc.cost("a", stage=ca.vertcat(x, x))
    with pytest.raises(ScenarioError, match="unknown player 'b'"):
        sc.cost("b", stage=x ** 2)
    sc.player("b", "u")
    sc.discrete_dynamics([x + u1])
    sc.cost("a", stage=x ** 2)
    with pytest.raises(ScenarioError, match="player 'b' has no cost"):
        sc.build(x0=[0.0], theta=[1.0])
    sc.cost("b", stage=x ** 2)
    with pytest.raises(ScenarioError, match="x0 has 2 entries, expected 1"):
        sc.build(x0=[0.0, 1.0], theta=[1.0])


def test_animate_writes_a_gif_with_one_frame_per_step(tmp_path):
    from PIL import Image
    cfg = write(tmp_path, "scenario: lunar_lander\nparameters: {horizon: 8}\nrho2: 4.0\nplots: false\n")
    assert main(["run", str(cfg), "--out", str(tmp_path / "out"), "--animate"]) == 0
    gif = Image.open(tmp_path / "out" / "animation.gif")
    assert gif.n_frames == 9 and gif.size[0] > 2 * gif.size[1]     # three panels side by side
