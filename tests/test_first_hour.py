"""A researcher's first hour (issue 28): what a newcomer reads and types, pinned. Commands and
text (items 1–7), inputs that slipped through (12–15) and trust (16); the figures (8–11) are
pinned in tests/test_figures.py."""

import json
import re

import numpy as np
import pytest

from intentdemo.cli import main, parser
from intentdemo.experiment.config import SweepConfig
from intentdemo.io.catalog import shipped_configs
from intentdemo.studies.sweep import summarize

from conftest import REPO


def run_cli(capsys, *argv) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


# -- 2. where results go ----------------------------------------------------------------------------
def test_a_copied_config_writes_to_the_named_default_folder_and_says_so(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    code, out, _ = run_cli(capsys, "init", "h2_lunar_lander", "mine")
    assert code == 0 and "results go to runs/h2_lunar_lander in the current folder" in out
    code, out, _ = run_cli(capsys, "run", "mine/h2_lunar_lander.yaml", "--set", "plots=false")
    assert code == 0 and (tmp_path / "runs" / "h2_lunar_lander" / "results.json").is_file()
    assert out.splitlines()[-1] == ("wrote runs/h2_lunar_lander/: results.json, config.yaml (the "
                                    "default --out: runs/<config name> in the current folder)")
    code, out, _ = run_cli(capsys, "run", "h2_lunar_lander", "--out", "here")
    assert out.splitlines()[-1] == "wrote here/: results.json, config.yaml, 5 figures"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["here", "mine", "runs"]  # no lock left
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == ["h2_lunar_lander"]
    for command in ("run", "sweep", "compare", "fit"):
        text = " ".join(parser()._subparsers._group_actions[0].choices[command].format_help().split())
        assert "default runs/<config name> in the current folder, wherever the config file is" in text


# -- 3. the summary's steps→θ* column -------------------------------------------------------------
def test_the_run_summary_explains_its_steps_column(tmp_path, capsys):
    code, out, _ = run_cli(capsys, "run", "h2_lunar_lander", "--out", str(tmp_path / "o"),
                           "--set", "plots=false", "--set", "metrics.convergence_fraction=0.1")
    lines = out.splitlines()
    legend = next(k for k, line in enumerate(lines) if line.startswith("steps→θ*:"))
    assert lines[legend - 1].startswith("complete")                 # right under the table
    assert lines[legend] == ("steps→θ*: per θ* segment, the steps until ‖θ̂ − θ*‖ ≤ 0.1 × its value "
                             "at the segment start (\"-\": never; metrics.convergence_fraction)")


# -- 5. listings, help, messages ------------------------------------------------------------------
def test_configs_lists_whole_sentences_in_aligned_wrapped_columns(capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "100")
    code, out, _ = run_cli(capsys, "configs")
    lines = out.splitlines()
    indent = max(map(len, shipped_configs())) + 2
    assert code == 0 and all(len(line) <= 100 for line in lines)
    entries = []
    for line in lines:
        if line[:1] != " ":
            name, text = line[:indent].strip(), line[indent:]
            entries.append([name, text])
        else:
            assert line[:indent].strip() == "" and line[indent] != " "   # under its column
            entries[-1][1] += " " + line[indent:]
    assert [n for n, _ in entries] == list(shipped_configs())
    for name, text in entries:
        assert text.endswith("."), (name, text)                      # never cut mid-sentence
    described = dict(entries)
    assert described["h2_lunar_lander"] == ("Paper H2: the pre-computed teaching law π̄¹ conveys an "
                                            "unforeseen change of intent.")
    assert described["h1_bimanual_ratio_sweep"].endswith("of the left arm's demonstration.")


def test_scenarios_of_a_file_without_docstring_says_so(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "300")
    (tmp_path / "bare.py").write_text("from intentdemo import ScenarioBuilder\nPARAMETERS = {}\n"
                                      "def build(p):\n    pass\n")
    code, out, _ = run_cli(capsys, "scenarios", str(tmp_path / "bare.py"))
    assert code == 0
    assert out.splitlines()[-1].split(None, 1) == [str(tmp_path / "bare.py"),
                                                  "(no description: the file has no docstring)"]


def test_help_is_plain_text_with_shipped_name_examples():
    text = parser().format_help()
    assert "``" not in text and ":mod:" not in text and ":func:" not in text
    assert "intentdemo run h2_lunar_lander" in text and "configs/" not in text
    assert "'scenario:' may name a Python file" in text


def test_init_names_every_existing_file_in_the_plural(tmp_path, capsys):
    assert main(["init", "h2_lunar_lander", str(tmp_path), "--with-scenario"]) == 0
    code, _, err = run_cli(capsys, "init", "h2_lunar_lander", str(tmp_path), "--with-scenario")
    assert code == 2 and err.strip() == (f"error: intentdemo init: {tmp_path}/h2_lunar_lander.yaml, "
                                         f"{tmp_path}/lunar_lander.py exist (use --force to overwrite)")
    code, _, err = run_cli(capsys, "init", "h2_lunar_lander", str(tmp_path))
    assert "h2_lunar_lander.yaml exists (use --force" in err


def test_sweep_summary_prints_values_as_short_as_the_grid_allows():
    grid = [float(v) for v in np.linspace(0.1, 0.9, 10)] + [2.0]
    rows = [{"point": k, "status": "ok", "model": "active", "parameters.theta": v, "regret.a": 1.0}
            for k, v in enumerate(grid)]
    text = summarize(rows, SweepConfig(grid={"parameters.theta": grid}), len(rows), len(rows))
    first = [line.split()[0] for line in text.splitlines()[2:2 + len(rows)]]
    assert first == ["0.1", "0.189", "0.278", "0.367", "0.456", "0.544", "0.633", "0.722", "0.811",
                     "0.9", "2"]


def test_plot_of_a_missing_folder_says_no_such_folder(tmp_path, capsys):
    code, _, err = run_cli(capsys, "plot", str(tmp_path / "nope"))
    assert code == 2 and err.strip() == f"error: {tmp_path / 'nope'}: no such folder"


@pytest.mark.parametrize("override, message", [
    ("noise.sigma={bob: 1}", "key 'noise.sigma.bob': no such player"),
    ("parameters.theta=[1, 2]", "key 'parameters.theta': expected a list of 1 entries"),
    ("theta_schedule=[{t: 100, theta: [1]}]", "key 'theta_schedule[0]': step t = 100 is outside the horizon 0..60 (t is a step index; time t·dt, dt = 0.2 s)"),
])
def test_an_error_found_with_the_scenario_names_the_set_override(override, message, tmp_path, capsys):
    code, _, err = run_cli(capsys, "run", "h2_lunar_lander", "--set", override, "--out", str(tmp_path))
    assert code == 2 and err.startswith(f"error: h2_lunar_lander --set {override}: {message}")


# -- 15. a recursive YAML alias -------------------------------------------------------------------
@pytest.mark.parametrize("value", ["&a [*a]", "&a {x: *a}"])
def test_a_recursive_alias_in_a_set_value_is_a_config_error(value, tmp_path, capsys):
    code, _, err = run_cli(capsys, "run", "h2_lunar_lander", "--set", f"parameters={value}",
                           "--out", str(tmp_path / "o"))
    assert code == 2 and "internal error" not in err
    assert err.strip() == (f"error: --set 'parameters={value}': the value, line 1: the alias *a "
                           "refers to the block it is inside (&a, line 1): a recursive structure "
                           "is no config value")


def test_a_recursive_alias_in_a_file_names_its_lines(tmp_path, capsys):
    cfg = tmp_path / "rec.yaml"
    cfg.write_text("scenario: lunar_lander\nparameters: &p\n  mle_step: 0.3\n  x0: *p\n")
    code, _, err = run_cli(capsys, "run", str(cfg), "--out", str(tmp_path / "o"))
    assert code == 2 and err.strip() == (f"error: {cfg}, line 4: the alias *p refers to the block it "
                                         "is inside (&p, line 2): a recursive structure is no config "
                                         "value")
    cfg.write_text("scenario: lunar_lander\nrho2: &r 2.0\nrho1: *r\nplots: false\n")   # no cycle: fine
    assert main(["run", str(cfg), "--out", str(tmp_path / "o")]) == 0


# -- 16. a config's scenario file is code -----------------------------------------------------------
SHADOW = "import pathlib\npathlib.Path({marker!r}).write_text('ran')\nPARAMETERS = {{}}\n" \
         "def build(p):\n    raise SystemExit('the shadow ran')\n"


def test_a_shipped_config_never_runs_a_scenario_file_of_the_current_folder(tmp_path, monkeypatch, capsys):
    marker = tmp_path / "marker"
    for name in ("lunar_lander.py", "h2_lunar_lander.py"):
        (tmp_path / name).write_text(SHADOW.format(marker=str(marker)))
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))                   # even on the import path
    code, out, _ = run_cli(capsys, "run", "h2_lunar_lander", "--out", "out", "--set", "plots=false")
    assert code == 0 and not marker.exists()
    assert json.loads((tmp_path / "out" / "results.json").read_text())["scenario"]["source"] == "lunar_lander"
    assert main(["plot", "out"]) == 0 and not marker.exists()    # the scene: the shipped hooks
    assert main(["sweep", "h1_bimanual_ratio_sweep", "--out", "sw", "--workers", "1",
                 "--set", "sweep.grid.ratio=[1]", "--set", "plots=false"]) == 0
    assert not marker.exists()
    # a copied config whose scenario file is missing: looked for beside the config, nowhere else
    assert main(["init", "h2_lunar_lander", "mine", "--with-scenario"]) == 0
    (tmp_path / "mine" / "lunar_lander.py").unlink()
    capsys.readouterr()
    code, _, err = run_cli(capsys, "run", "mine/h2_lunar_lander.yaml", "--out", "o2")
    assert code == 2 and not marker.exists()
    assert f"scenario file {tmp_path / 'mine' / 'lunar_lander.py'} not found" in err
    # named explicitly (a path), the file does run: that is what a path means
    code, _, err = run_cli(capsys, "run", "h2_lunar_lander", "--set", "scenario=lunar_lander.py", "--out", "o3")
    assert code == 2 and marker.exists() and "the shadow ran" in err


def test_the_trust_note_is_where_users_read():
    readme, errors = (REPO / "README.md").read_text(), (REPO / "docs" / "errors.md").read_text()
    for text in (readme, errors):
        flat = " ".join(text.split())
        assert re.search(r"runs when the config is loaded", flat)
        assert "never one in the current folder" in flat


# -- 4. theta_schedule[].t is a step, said everywhere ------------------------------------------------
def test_theta_schedule_t_is_a_step_everywhere_a_user_reads_it(tmp_path):
    from intentdemo.experiment.config import load_config, reference_rows
    from intentdemo.experiment.pipeline import run_experiment
    from intentdemo.figures.run import PlotData, run_figures
    from intentdemo.io.results import load_results
    row = next(r for r in reference_rows() if r[0] == "theta_schedule[].t")
    assert row[1] == "int in [0, inf)" and row[3].startswith("first step index t") and "not seconds" in row[3]
    assert "**Times are steps.**" in (REPO / "docs" / "yaml_reference.md").read_text()
    cfg = load_config("h2_lunar_lander", {"plots": False})
    run_experiment(cfg, "h2").save(tmp_path)
    data = load_results(tmp_path)
    run = PlotData(data)
    assert run.schedule_text() == "θ*: landing target = 25 m; landing target = 50 m from step 20 (4 s)"
    scene = run_figures(data)["scene"].axes[0]
    assert "θ* switch at step 20 (4 s)" in {t.get_text() for t in scene.get_legend().get_texts()}
    import matplotlib.pyplot as plt
    plt.close("all")


# -- 7. a fit of the config's own noise-free run ----------------------------------------------------
def test_fitting_a_run_of_the_same_config_says_it_is_reproduced_exactly(tmp_path, capsys):
    assert main(["run", "h2_lunar_lander", "--out", str(tmp_path / "run"), "--set", "plots=false"]) == 0
    capsys.readouterr()
    code, out, _ = run_cli(capsys, "fit", "h2_lunar_lander", "--observations",
                           str(tmp_path / "run" / "results.json"), "--out", str(tmp_path / "fit"),
                           "--set", "plots=false")
    assert code == 0
    note = next(line for line in out.splitlines() if line.startswith("note:"))
    assert note.startswith("note: the config's own learner model reproduces the observed controls of "
                           "autopilot exactly (residual rms 0; 0 Ipopt iterations: the start is the "
                           "optimum): noise-free play of this very model")
    fit = json.loads((tmp_path / "fit" / "fit.json").read_text())
    assert fit["sigma"]["autopilot"] < 1e-9                      # at the floor, as the note says
    # play with noise: a real fit, no note
    assert main(["run", "h2_lunar_lander", "--out", str(tmp_path / "noisy"), "--set", "plots=false",
                 "--set", "noise.sigma={autopilot: 0.1}"]) == 0
    capsys.readouterr()
    code, out, _ = run_cli(capsys, "fit", "h2_lunar_lander", "--observations",
                           str(tmp_path / "noisy" / "results.json"), "--out", str(tmp_path / "fit2"),
                           "--set", "plots=false")
    assert code == 0 and "note:" not in out
    assert abs(json.loads((tmp_path / "fit2" / "fit.json").read_text())["sigma"]["autopilot"] - 0.1) < 0.02


# -- 12. a singular demonstration problem is no valid result ---------------------------------------
def cost_to_go_hessian(problem, demo, params, t, h=1e-3):
    """∂²J/∂u_t² by central differences: u_t moved by h·eₐ + h·e_b, every other step following the
    teaching law (the demonstration's own rollout and cost, nothing of verify's)."""
    m = problem.m
    def J(delta):
        alpha = np.zeros((problem.horizon, m))
        alpha[t] = -delta
        X, U = problem.rollout(demo.X[0], demo.policy.u_ref, demo.policy.x_ref, demo.policy.P, alpha, params)
        return problem.costs(X, U, params)[0]
    E = np.eye(m) * h
    return np.array([[(J(E[a] + E[b]) - J(E[a] - E[b]) - J(E[b] - E[a]) + J(-E[a] - E[b])) / (4 * h * h)
                      for b in range(m)] for a in range(m)])


@pytest.mark.parametrize("rho1, error", [(0.0, True), (1.0, False)])
def test_the_demonstration_problem_needs_a_definite_control_hessian(rho1, error):
    from intentdemo.experiment import verify
    from intentdemo.experiment.config import load_config
    from intentdemo.experiment.demonstration import demonstrate
    from intentdemo.experiment.pipeline import prepare
    cfg = load_config("h1_bimanual_ratio_sweep", {"rho1": rho1, "rho2": 1.0, "sweep": {}})  # LQ: exact
    setup = prepare(cfg, "t")
    demo = demonstrate(setup, cfg, "t")
    problem = setup.system.problem
    (d,) = verify.demonstration(setup.scenario, problem, demo, setup.params, rho1)
    H = cost_to_go_hessian(problem, demo, setup.params, d.t)
    lam = np.linalg.eigvalsh(0.5 * (H + H.T)).min()
    assert abs(lam - d.value) <= 1e-6 * max(1.0, np.abs(H).max())   # the same curvature, independently
    if error:
        assert d.level == "error" and d.code == "demonstration_not_minimum" and d.player == "left"
        assert abs(lam) < 1e-6 and "singular" in d.message and "give ρ1 > 0 (key 'rho1')" in d.message
    else:
        assert d.level == "info" and d.code == "demonstration_minimum" and lam > 1e-6


def test_rho1_zero_with_a_singular_demonstration_is_reported_invalid(tmp_path, capsys):
    code, out, _ = run_cli(capsys, "run", "h4_furniture_theta_1.1", "--set", "rho1=0", "--set", "rho2=1",
                           "--set", "plots=false", "--out", str(tmp_path))
    assert code == 1 and out.startswith("INVALID RESULT (valid: false):\nerror: [demonstration_not_minimum] "
                                        "player 'human''s demonstration problem has no strict minimum")
    assert json.loads((tmp_path / "results.json").read_text())["valid"] is False


# -- 13. compare checks what run checks ------------------------------------------------------------
def test_compare_on_a_nonconvex_game_stops_with_runs_errors_before_ipopt(tmp_path, capsys, monkeypatch):
    import intentdemo.studies.compare as compare
    monkeypatch.setattr(compare, "solve_nlp", lambda *a, **k: pytest.fail("Ipopt must not be reached"))
    cfg = tmp_path / "neg.yaml"
    cfg.write_text("scenario: lunar_lander\nparameters: {human_effort_weight: -1.0}\nrho2: 4.0\nplots: false\n")
    code, out, err = run_cli(capsys, "compare", str(cfg), "--out", str(tmp_path / "o"),
                             "--set", "compare.starts=[cold]")
    assert code == 1 and not (tmp_path / "o").exists()
    lines = err.splitlines()
    assert lines[0] == (f"error: {cfg} --set compare.starts=[cold]: not compared: a run of this config "
                        "is invalid before any NLP (intentdemo run gives the same errors):")
    assert lines[1].startswith("error: [nonconvex_cost] player 'human''s stage cost is not convex")
    assert {"nonconvex_cost", "not_local_nash", "demonstration_not_minimum"} == \
        {re.match(r"error: \[(\w+)\]", line).group(1) for line in lines[1:]}


def test_compare_refuses_a_sweep_block_unless_cleared(tmp_path, capsys, monkeypatch):
    import intentdemo.studies.compare as compare
    from intentdemo import api
    from intentdemo.io.errors import ConfigError
    code, _, err = run_cli(capsys, "compare", "h1_bimanual_ratio_sweep", "--out", str(tmp_path))
    assert code == 2 and err.strip() == (
        "error: h1_bimanual_ratio_sweep: the config has a 'sweep' block; intentdemo compare solves one "
        "demonstration problem: remove the block or compare the base config with --set 'sweep={}' "
        "(and a point's keys, e.g. --set rho2=4); sweep with 'intentdemo sweep h1_bimanual_ratio_sweep'")
    with pytest.raises(ConfigError, match="has a 'sweep' block"):
        api.compare("h1_bimanual_ratio_sweep")
    class Reached(Exception):
        pass

    def prepare(cfg, *args, **kwargs):
        assert not cfg.sweep.active
        raise Reached
    monkeypatch.setattr(compare, "prepare", prepare)
    with pytest.raises(Reached):                 # the base config, the block cleared: compared
        api.compare("h1_bimanual_ratio_sweep", sweep={})


# -- 14. messages name the file, the player and the key --------------------------------------------
SINGULAR = '''
from intentdemo import GradientMLE, ScenarioBuilder
PARAMETERS = {"alpha": 0.2}
def build(p):
    sc = ScenarioBuilder("tug", dt=0.1, horizon=30)
    pos, vel = sc.state("pos vel")
    goal, = sc.intent("goal")
    a1, = sc.player("leader", "a")
    a2, = sc.player("helper", "a", estimator=GradientMLE(step=p["alpha"], initial=[0.0]))
    sc.continuous_dynamics([vel, a1 + a2], method="rk4")
    sc.cost("leader", stage=(pos - goal) ** 2 + a1 ** 2, terminal=10 * (pos - goal) ** 2)
    sc.cost("helper", stage=(pos - goal) ** 2)
    return sc.build(x0=[0.0, 0.0], theta=[1.0])
'''


def test_a_singular_control_cost_names_the_player_and_the_config(tmp_path, capsys):
    (tmp_path / "tug.py").write_text(SINGULAR)
    (tmp_path / "tug.yaml").write_text("scenario: tug.py\nrho2: 1.0\nplots: false\n")
    code, _, err = run_cli(capsys, "run", str(tmp_path / "tug.yaml"), "--out", str(tmp_path / "o"))
    assert code == 1
    assert err.startswith(f"error: {tmp_path / 'tug.yaml'}: tug_game: the feedback-Nash Riccati recursion "
                          "produced non-finite gains at step t = 29")
    assert ("the likely cause: player 'helper''s stage cost has a singular Hessian in its own controls (a) "
            "at every step of the zero-control rollout") in err
    assert err.strip().endswith("give its controls a stage cost (e.g. + w·‖u‖²)")


def test_the_convexity_error_names_the_config_file(tmp_path, capsys):
    cfg = tmp_path / "neg.yaml"
    cfg.write_text("scenario: lunar_lander\nparameters: {human_effort_weight: -1.0}\nplots: false\n")
    code, out, _ = run_cli(capsys, "run", str(cfg), "--out", str(tmp_path / "o"))
    line = next(line for line in out.splitlines() if "[nonconvex_cost]" in line)
    assert code == 1 and line.endswith("it depends on the scenario parameters 'human_effort_weight' = -1 "
                                       f"(negative) (keys 'parameters.<name>' of {cfg})")


@pytest.mark.parametrize("override, key", [("parameters.mle_step=3", "depends on key 'parameters.mle_step'"),
                                           ("learners={autopilot: {step: 3}}", "is set by key 'learners.autopilot'")])
def test_a_diverging_estimator_names_its_config_key(override, key, tmp_path, capsys):
    code, out, _ = run_cli(capsys, "run", "h2_lunar_lander", "--set", override, "--set", "plots=false",
                           "--out", str(tmp_path))
    assert code == 1
    diverging = [line for line in out.splitlines() if "[diverging]" in line and "estimate diverges" in line]
    unstable = [line for line in out.splitlines() if "[estimator_unstable]" in line]
    assert diverging and unstable
    for line in diverging + unstable:
        assert line.endswith(f"its estimator (gradient_mle: step = 3, initial = 0) {key}"), line
