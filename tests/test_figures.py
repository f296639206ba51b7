"""Figures: units and labels declared once on the scenario's symbols, recorded in results.json and
used by every figure of every shipped config; `intentdemo plot` re-draws from the JSON alone;
sweep figures say how many points reached θ*. Checked on matplotlib's objects, not pixels."""

import json
import re
import shutil

import matplotlib.pyplot as plt
import numpy as np
import pytest

from intentdemo import ScenarioBuilder, ScenarioError
from intentdemo.cli import main
from intentdemo.experiment.config import SweepConfig, load_config
from intentdemo.experiment.pipeline import run_experiment
from intentdemo.figures.run import PlotData, model_style, run_figures
from intentdemo.io.results import Results, load_results
from intentdemo.studies.sweep import _mean_std, run_sweep
from intentdemo.figures.sweep import figure_metrics, sweep_figures

from conftest import REPO

CONFIGS = sorted(REPO.glob("configs/*.yaml"))
RUN_CONFIGS = [p for p in CONFIGS if not load_config(p).sweep.active]
SWEEP_CONFIGS = [p for p in CONFIGS if load_config(p).sweep.active]
SMALL_GRID = {"ratio": [1, 4], "noise.seed": [0, 1], "parameters.theta": [0.1, 0.81],
              "parameters.start_seed": [0, 1], "solver.game.expansion": ["truth", "prior"],
              "solver.game.theta_gain": ["lq"], "noise.sigma.autopilot": [0.01, 0.1],
              "noise.sigma.right": [0.002, 0.02], "noise.sigma.robot": [0.003, 0.03],
              "parameters.estimator": ["gaussian", "gradient_mle"], "parameters.theta[1]": [0.375, 1.625]}


def saved(cfg_path, folder) -> Results:
    """A config's run, written to ``folder`` and read back from its results.json."""
    cfg = load_config(cfg_path)
    cfg.plots = False
    run_experiment(cfg, str(cfg_path)).save(folder)
    return load_results(folder)


def legend_texts(fig) -> set[str]:
    out = set()
    for legend in [ax.get_legend() for ax in fig.axes] + list(fig.legends):
        if legend is not None:
            out |= {t.get_text() for t in legend.get_texts()}
    return out


def labelled(ax) -> bool:
    return bool(ax.get_xlabel()) and bool(ax.get_ylabel()) and bool(ax.get_title())


# -- declaring units and labels -------------------------------------------------------------------
def test_units_and_labels_are_declared_once_and_recorded():
    sc = ScenarioBuilder("u", dt=0.1, horizon=3)
    px, vx = sc.state("px vx", unit=["m", "m/s"], label=["position", "velocity"])
    g, = sc.intent("goal", unit="m", label="goal position")
    a, = sc.player("a", "acc", unit="m/s²")
    b, = sc.player("b", "acc")
    sc.discrete_dynamics([px + 0.1 * vx, vx + 0.1 * (a + b)])
    sc.cost("a", stage=(px - g) ** 2 + a ** 2)
    sc.cost("b", stage=b ** 2)
    s = sc.build(x0=[0, 0], theta=[1])
    assert [q.axis_label for q in s.states] == ["position [m]", "velocity [m/s]"]
    assert s.intents[0].axis_label == "goal position [m]"
    assert s.players[0].controls[0].axis_label == "acc [m/s²]"
    assert s.players[1].controls[0].axis_label == "acc"            # no unit: the label alone
    sym = s.symbols()
    assert sym["state"][1] == {"name": "vx", "unit": "m/s", "label": "velocity"}
    assert sym["controls"]["a"] == [{"name": "acc", "unit": "m/s²", "label": "acc"}]


@pytest.mark.parametrize("kwargs, message", [
    (dict(unit=["m"]), "unit must be a string or a list of 2"),
    (dict(label="both"), "one label string for 2 names"),
    (dict(unit=["m", 3]), "unit must be a string or a list of 2"),
])
def test_bad_units_and_labels_are_named(kwargs, message):
    with pytest.raises(ScenarioError, match=message):
        ScenarioBuilder("bad", dt=0.1, horizon=3).state("px py", **kwargs)


# -- every figure of every shipped config ----------------------------------------------------------
@pytest.mark.parametrize("cfg_path", RUN_CONFIGS, ids=lambda p: p.stem)
def test_every_run_figure_has_units_legends_and_its_panels(cfg_path, tmp_path):
    data = saved(cfg_path, tmp_path)
    run = PlotData(data)
    quantities = run.states + run.intents + [q for c in run.controls.values() for q in c]
    assert all(q.unit for q in quantities), "every shipped scenario declares every unit"
    models = list(run.models)
    figures = run_figures(data)
    try:
        assert list(figures) == ["scene", "trajectory", "controls", "estimates", "costs"]
        panels = {name: fig.axes for name, fig in figures.items()}
        assert len(panels["scene"]) == 1
        assert len(panels["trajectory"]) == len(run.states)
        assert len(panels["controls"]) == sum(len(c) for c in run.controls.values())
        assert len(panels["estimates"]) == len(run.uncertain) * len(run.intents)
        assert len(panels["costs"]) == 2 * len(run.players)
        for name, fig in figures.items():
            assert all(labelled(ax) for ax in fig.axes), name
            shown = [model_style(m)[2] for m in models if not (name == "estimates" and m == "complete")]
            assert set(shown) <= legend_texts(fig), (name, legend_texts(fig))
        scene = panels["scene"][0]
        assert "[m]" in scene.get_xlabel() and "[m]" in scene.get_ylabel()
        assert [ax.get_ylabel() for ax in panels["trajectory"]] == [q.axis_label for q in run.states]
        assert [ax.get_ylabel() for ax in panels["controls"]] == \
            [q.axis_label for p in run.players for q in run.controls[p]]
        assert {ax.get_ylabel() for ax in panels["estimates"]} == {q.axis_label for q in run.intents}
        assert all(ax.get_xlabel() == "time [s]" for n in ("trajectory", "controls", "estimates", "costs")
                   for ax in panels[n])
    finally:
        plt.close("all")


def test_estimate_band_is_one_standard_deviation_not_the_variance(tmp_path):
    data = saved(REPO / "configs" / "h4_furniture_theta_0.3.yaml", tmp_path)
    fig = run_figures(data)["estimates"]
    ax = fig.axes[0]
    band = next(c for c in ax.collections if "active" in c.get_label())
    estimate = json.loads((tmp_path / "results.json").read_text())["models"]["active"]["estimate"]
    mean = np.asarray(estimate["robot"]["mean"])[:, 0]
    cov = np.asarray(estimate["robot"]["cov"])[:, 0, 0]
    top = band.get_paths()[0].vertices[:, 1].max()
    i = int(np.argmax(mean + np.sqrt(cov)))
    assert top == pytest.approx(mean[i] + np.sqrt(cov[i]))
    assert cov[0] != pytest.approx(np.sqrt(cov[0]))       # Σ₀ = 0.4: σ and Σ differ
    plt.close("all")


@pytest.mark.parametrize("cfg_path", SWEEP_CONFIGS, ids=lambda p: p.stem)
def test_every_sweep_figure_is_labelled_in_words(cfg_path, tmp_path):
    cfg = load_config(cfg_path)
    cfg.sweep.grid = {k: SMALL_GRID[k] for k in cfg.sweep.grid}
    cfg.plots = False
    run_sweep(cfg, tmp_path, where=cfg_path.name, workers=1, progress_stream=open("/dev/null", "w"))
    from intentdemo.studies.sweep import collect, plan
    from intentdemo.figures.sweep import recorded_symbols
    rows, series = collect(plan(cfg, "t"), tmp_path / "points", cfg.sweep.path_states)
    figures = sweep_figures(rows, series, cfg.sweep, recorded_symbols(tmp_path))
    try:
        assert set(figures) == {"sweep_estimate_error", "sweep_metrics"}
        for name, fig in figures.items():
            for ax in fig.axes:
                assert labelled(ax) and "." not in ax.get_title() and "." not in ax.get_xlabel()
            assert {model_style(m)[2] for m in cfg.models if m != "complete"} <= legend_texts(fig)
        metrics = figures["sweep_metrics"]
        assert any("[m]" in ax.get_ylabel() for ax in metrics.axes)        # path deviation
        if next(iter(cfg.sweep.grid)) == "parameters.theta":        # the plots' group key
            label = {"platooning": "θ*: target lane (lateral position) [m]",
                     "lunar_lander": "θ*: landing target [m]"}[cfg.scenario]
            assert metrics.axes[0].get_xlabel() == label
    finally:
        plt.close("all")


# -- points that never reached θ* ------------------------------------------------------------------
def test_summary_and_sweep_plot_say_how_many_points_reached():
    assert _mean_std([1.0, None, 3.0]) == "2±1 (2 of 3)"
    assert _mean_std([None, None]) == "- (0 of 2)"
    assert _mean_std([1.0, 3.0]) == "2±1"
    rows = [{"point": k, "status": "ok", "model": "active", "ratio": r,
             "steps_to_reach.b": steps, "regret.a": 1.0}
            for k, (r, steps) in enumerate([(1, 4), (1, None), (2, None), (2, None)])]
    fig = figure_metrics(rows, SweepConfig(grid={"ratio": [1, 2]}), {})
    steps = next(ax for ax in fig.axes if "steps until the estimate of 'b'" in ax.get_title())
    notes = {t.get_text() for t in steps.texts}
    assert notes == {"1/2 reached", "0/2 reached"}
    assert "k/n reached" in fig._suptitle.get_text()
    plt.close(fig)


# -- re-plotting without re-solving ----------------------------------------------------------------
def test_plot_redraws_a_run_from_results_json_alone(tmp_path, monkeypatch):
    out = tmp_path / "run"
    assert main(["run", str(REPO / "configs" / "h4_furniture_theta_1.1.yaml"), "--out", str(out)]) == 0
    first = {p.name for p in out.glob("*.png")}
    assert first == {"scene.png", "trajectory.png", "controls.png", "estimates.png", "costs.png"}
    moved = tmp_path / "elsewhere"
    moved.mkdir()
    shutil.copy(out / "results.json", moved)                     # results.json alone
    import intentdemo.experiment.pipeline
    monkeypatch.setattr(intentdemo.experiment.pipeline, "run_experiment",
                        lambda *a, **k: pytest.fail("plot must not solve"))
    assert main(["plot", str(moved), "--format", "pdf"]) == 0
    assert {p.name for p in moved.glob("*.pdf")} == {n.replace(".png", ".pdf") for n in first}
    titles = {n: [ax.get_title() for ax in f.axes] for n, f in run_figures(load_results(moved)).items()}
    assert titles["trajectory"] == ["robot handle x", "robot handle y", "table angle ψ"]
    plt.close("all")


def test_plot_redraws_a_sweep_and_a_folder_of_folders(tmp_path):
    cfg = load_config(REPO / "configs" / "h1_bimanual_ratio_sweep.yaml")
    cfg.sweep.grid = {"ratio": [1, 4]}
    run_sweep(cfg, tmp_path / "report" / "h1", workers=1, progress_stream=open("/dev/null", "w"))
    for png in (tmp_path / "report" / "h1").glob("*.png"):
        png.unlink()
    saved = tmp_path / "report" / "h1" / "config.yaml"      # as if written by another version:
    saved.write_text(saved.read_text().replace("rho1: 1.0", "rho1: 1.5"))   # re-planning would miss
    assert main(["plot", str(tmp_path / "report"), "--format", "svg"]) == 0
    assert {p.name for p in (tmp_path / "report" / "h1").glob("*.svg")} == \
        {"sweep_estimate_error.svg", "sweep_metrics.svg"}
    from intentdemo.studies.sweep import saved_sweep
    rows, series, _ = saved_sweep(tmp_path / "report" / "h1")
    assert {r["status"] for r in rows} == {"ok"} and len(rows) == 2 * 3 and len(series) == 2 * 3
    assert len([s for s in series if s[1] != "complete"]) == 2 * 2  # what the error figure draws


def test_plot_of_a_folder_without_results_is_a_clear_error(tmp_path, capsys):
    assert main(["plot", str(tmp_path)]) == 2
    assert "nothing to plot" in capsys.readouterr().err
    (tmp_path / "results.json").write_text("{}")
    assert main(["plot", str(tmp_path)]) != 0
    assert "not a results.json" in capsys.readouterr().err


def test_older_results_without_symbols_still_plot_with_the_names(tmp_path):
    data = saved(REPO / "configs" / "prop1_lunar_lander.yaml", tmp_path)
    del data.scenario["symbols"]
    fig = run_figures(data)["trajectory"]
    assert [ax.get_ylabel() for ax in fig.axes[:4]] == ["px", "py", "vx", "vy"]
    plt.close("all")


def test_animation_title_shows_every_theta_component(tmp_path):
    run = PlotData(saved(REPO / "configs" / "h2_lunar_lander.yaml", tmp_path))
    assert run.theta_text(np.array([25.0])) == "landing target = 25 m"
    run.intents = run.intents + [type(run.intents[0])("y_goal", "m", "landing height")]
    assert run.theta_text(np.array([25.0, 2.5])) == "landing target = 25 m, landing height = 2.5 m"


def test_comparison_figure_labels_every_panel_with_its_unit(tmp_path, monkeypatch):
    from intentdemo.figures.comparison import plot_comparison
    from intentdemo.studies.compare import run_comparison
    cfg = load_config(REPO / "configs" / "h4_furniture_theta_1.1.yaml")
    comp = run_comparison(cfg)
    close = plt.close
    monkeypatch.setattr(plt, "close", lambda fig: None)          # keep the figure to inspect it
    plot_comparison(comp, tmp_path / "comparison.png")
    axes = plt.gcf().axes
    assert [ax.get_ylabel() for ax in axes] == ["robot handle x [m]", "robot handle y [m]",
                                                "table angle ψ [rad]", "desired table angle [rad]",
                                                "handle x velocity [m/s]", "handle y velocity [m/s]"]
    assert all(ax.get_xlabel() == "time [s]" for ax in axes)
    close("all")


HOOKLESS = '''
from intentdemo import GradientMLE, ScenarioBuilder
PARAMETERS = {"goal": [1.0]}
def build(p):
    sc = ScenarioBuilder("line", dt=0.1, horizon=5)
    x, = sc.state("x", unit="m")
    th, = sc.intent("goal", unit="m")
    a, = sc.player("a", "u", unit="m/s")
    b, = sc.player("b", "u", unit="m/s", estimator=GradientMLE(0.1, [0.0]))
    sc.continuous_dynamics([a + b], method="euler")
    sc.cost("a", stage=(x - th) ** 2 + a ** 2, terminal=(x - th) ** 2)
    sc.cost("b", stage=(x - th) ** 2 + b ** 2)
    return sc.build(x0=[0.0], theta=p["goal"])
'''


def test_a_scenario_without_scene_hooks_gets_a_default_scene_and_animation(tmp_path):
    from PIL import Image
    (tmp_path / "line.py").write_text(HOOKLESS)
    (tmp_path / "line.yaml").write_text("scenario: line.py\nrho1: 1.0\nrho2: 1.0\n")
    assert main(["run", str(tmp_path / "line.yaml"), "--out", str(tmp_path / "out"), "--animate"]) == 0
    assert Image.open(tmp_path / "out" / "animation.gif").n_frames == 6
    scene = run_figures(load_results(tmp_path / "out"))["scene"].axes[0]
    assert scene.get_xlabel() == "x [m]" and len(scene.lines) > 0
    plt.close("all")


def test_reproduce_figures_are_redrawn_from_the_report_folder_alone(tmp_path, monkeypatch):
    from intentdemo.studies import reproduce as rep
    from intentdemo.figures.reproduce import FIGURES
    out = tmp_path / "report"
    rep.reproduce(out, quick=True, checks=[rep.check_h2, rep.check_prop1, rep.check_prop2])
    claims = json.loads((out / "claims.json").read_text())["claims"]
    assert [c["figure"] for c in claims] == ["h2_lunar_lander.png", "prop1.png", "prop2.png"]
    for png in out.rglob("*.png"):
        png.unlink()
    import intentdemo.experiment.pipeline
    monkeypatch.setattr(intentdemo.experiment.pipeline, "run_experiment",
                        lambda *a, **k: pytest.fail("plot must not solve"))
    assert main(["plot", str(out)]) == 0
    assert {p.name for p in out.glob("*.png")} == {"h2_lunar_lander.png", "prop1.png", "prop2.png"}
    assert (out / "runs" / "h2_lunar_lander" / "scene.png").is_file()
    values = {c["id"]: c["values"] for c in claims}
    h2 = FIGURES["h2_lunar_lander"](out, values)
    assert {model_style(m)[2] for m in ("active", "passive", "complete")} <= legend_texts(h2)
    assert all(labelled(ax) for ax in h2.axes)
    p1 = FIGURES["prop1"](out, values)
    assert p1.axes[0].get_yscale() == "log" and "[m]" in p1.axes[0].get_ylabel()
    passive = next(line for line in p1.axes[0].lines if line.get_label() == "passive")
    bound = next(line for line in p1.axes[0].lines if line.get_label().startswith("bound"))
    assert passive.get_zorder() >= bound.get_zorder()          # drawn over the bound, visible
    p2 = FIGURES["prop2"](out, values)
    diff = next(line for line in p2.axes[0].lines if line.get_label().startswith("active − complete"))
    assert diff.get_ydata()[-1] == pytest.approx(values["P2"]["active"] - values["P2"]["complete"])
    plt.close("all")


# -- issue 28: figures a newcomer can read (items 6, 8–11) ------------------------------------------
def overlaps(fig, a, b) -> bool:
    """Whether artists a and b overlap on the drawn canvas (display coordinates)."""
    fig.canvas.draw()
    ra, rb = a.get_window_extent(), b.get_window_extent()
    return ra.x0 < rb.x1 and rb.x0 < ra.x1 and ra.y0 < rb.y1 and rb.y0 < ra.y1


def raw_tex(fig) -> list[str]:
    """Texts of a figure with TeX-like markup outside $…$ (printed raw, not rendered)."""
    import re
    texts = [t.get_text() for t in fig.findobj(lambda a: hasattr(a, "get_text"))]
    return [t for t in texts if re.search(r"[_^]\{|\^R|_[a-zA-Z]\b|_t\b", re.sub(r"\$[^$]*\$", "", t))]


def test_belief_bands_stay_apart_and_no_legend_covers_them(tmp_path):
    data = saved(REPO / "configs" / "h4_furniture_theta_0.3.yaml", tmp_path)
    fig = run_figures(data)["estimates"]
    ax = fig.axes[0]
    bands = [c for c in ax.collections if c.get_label().endswith("±1σ")]
    assert [b.get_label() for b in bands] == ["active (Algorithm 1) ±1σ", "passive ±1σ"]
    first, second = bands
    assert first.get_hatch() is None and first.get_facecolor()[0][3] == pytest.approx(0.2)
    assert second.get_hatch() == "///" and len(second.get_facecolor()) == 0      # outlined, hatched, unfilled
    assert second.get_edgecolor()[0][:3] == pytest.approx(plt.matplotlib.colors.to_rgb(model_style("passive")[0]))
    assert not overlaps(fig, ax.get_legend(), ax)                       # outside the axes
    plt.close("all")


def test_the_furniture_scene_shows_the_table_and_prints_no_name_over_a_path(tmp_path):
    data = saved(REPO / "configs" / "h4_furniture_theta_0.3.yaml", tmp_path)
    fig = run_figures(data)["scene"]
    ax = fig.axes[0]
    assert len(ax.texts) == 0                                           # names are in the legend
    legend = {t.get_text() for t in ax.get_legend().get_texts()}
    assert {"start of the robot handle (t = 0)", "start of the human handle (t = 0)",
            "every 2 steps (0.2 s): position and pose"} <= legend
    T, k = data.scenario["horizon"], 2
    poses = [line for line in ax.lines if line.get_alpha() == 0.5 and line.get_linewidth() == 0.8]
    assert len(poses) == 3 * (T // k + 1)                               # every k ≈ T/10 steps, each model
    L = data.scenario["parameters"]["rod_length"]
    for line in poses:                                                  # the table: a rod of length L
        (x0, x1), (y0, y1) = line.get_xdata(), line.get_ydata()
        assert np.hypot(x1 - x0, y1 - y0) == pytest.approx(L)
    plt.close("all")


def report_with_h4(tmp_path) -> tuple:
    """A report folder holding the two H4 runs (what figure_h4 draws from)."""
    out = tmp_path / "report"
    for th in ("0.3", "1.1"):
        cfg = load_config(REPO / "configs" / f"h4_furniture_theta_{th}.yaml")
        cfg.plots = False
        run_experiment(cfg, th).save(out / "runs" / f"h4_furniture_theta_{th}")
    values = {"H4-belief": {"robot start p^R_0": [2.0, 2.0], "sensitivity": {
        "p^R_y0": [-2.0, 0.0, 2.0], "active/passive θ*=0.3": [0.67, 0.7, 2.21],
        "active/passive θ*=1.1": [0.45, 0.54, 0.68]}}}
    return out, values


def test_h4_panels_keep_theta_inside_the_frame_and_show_the_task_cost(tmp_path):
    from intentdemo.figures.reproduce import FIGURES
    out, values = report_with_h4(tmp_path)
    fig = FIGURES["h4_furniture"](out, values)
    axes = np.array(fig.axes).reshape(3, 2)
    for col, th in enumerate((0.3, 1.1)):
        lo, hi = axes[1, col].get_ylim()
        assert lo < th < hi and min(th - lo, hi - th) > 0.02 * (hi - lo)   # not on the frame
        assert "cumulative cost" in axes[2, col].get_title()             # the task cost H4 compares
        assert not overlaps(fig, axes[0, col].get_legend(), axes[0, col])
    assert "task cost" in fig._suptitle.get_text()
    geometry = FIGURES["h4_geometry"](out, values)
    assert raw_tex(fig) == [] and raw_tex(geometry) == []
    geometry.canvas.draw()
    ticks = [t.get_text() for t in geometry.axes[0].get_yticklabels() if t.get_text()]
    assert ticks and all(re.fullmatch(r"[0-9.]+", t) for t in ticks), ticks       # 0.5, 1, 2
    plt.close("all")


def test_prop1_figure_renders_its_maths(tmp_path):
    from intentdemo.studies import reproduce as rep
    from intentdemo.figures.reproduce import FIGURES
    out = tmp_path / "report"
    rep.reproduce(out, quick=True, checks=[rep.check_prop1])
    values = {c["id"]: c["values"] for c in json.loads((out / "claims.json").read_text())["claims"]}
    fig = FIGURES["prop1"](out, values)
    assert raw_tex(fig) == [] and fig.axes[1].get_ylabel().startswith("$")
    plt.close("all")


def test_comparison_draws_coinciding_starts_as_one_line_and_says_so():
    from types import SimpleNamespace
    from intentdemo.figures.comparison import coinciding, group_label
    X, U = np.linspace(0, 1, 12).reshape(6, 2), np.ones((5, 1))
    same = {name: SimpleNamespace(X=X + 1e-9, U=U, cost=2.0) for name in
            ("cold", "warm_primal", "passive", "perturbed_0", "perturbed_1", "perturbed_2", "warm_primal_dual")}
    solutions = {"iLQR": SimpleNamespace(X=X, U=U, cost=2.0)} | same | {
        "other": SimpleNamespace(X=X + 0.1, U=U, cost=3.0)}
    groups = coinciding(solutions)
    assert groups == [["iLQR", *same], ["other"]]
    assert group_label(groups[0], 2.0) == "iLQR and NLP from 7 starts: one solution, J = 2"
    assert group_label(["cold", "passive"], 3.0) == "NLP from 2 starts (cold, passive): one solution, J = 3"
    assert group_label(["other"], 3.0) == "NLP other, J = 3"


def synthetic_sweep():
    """Rows and error series of a ratio sweep: active depends on the ratio, passive does not; one
    point per ratio."""
    rows, series, t = [], [], np.linspace(0.0, 1.0, 5)
    for k, ratio in enumerate([0.5, 2.0, 8.0]):
        for model, regret in (("active", 1.0 / ratio), ("passive", 2.0)):
            rows.append({"point": k, "status": "ok", "model": model, "ratio": ratio,
                         "regret.a": regret, "regret.b": regret, "steps_to_reach.b": 3.0,
                         "path_deviation": 0.1})
            err = np.exp(-t * (ratio if model == "active" else 1.0))
            series.append(({"ratio": ratio}, model, "b", t, err))
    symbols = {"controls": {"a": [], "b": []}}
    return rows, series, symbols


def test_sweep_figures_of_single_runs_say_so_and_draw_no_spread():
    from matplotlib.collections import PolyCollection
    from intentdemo.figures.sweep import figure_estimate_error
    rows, series, symbols = synthetic_sweep()
    sweep = SweepConfig(grid={"ratio": [0.5, 2.0, 8.0]})
    fig = figure_metrics(rows, sweep, symbols)
    assert fig._suptitle.get_text() == "one run per group, no spread to show"
    assert len(fig.axes) == 4                                         # 2 × 2, no empty panel
    for ax in fig.axes:
        assert not [c for c in ax.collections if isinstance(c, PolyCollection)]   # no band
        assert all(not bars for _, _, bars in [c.lines for c in ax.containers])      # no error bars
    titles = [ax.get_title() for ax in fig.axes]
    assert titles[0] == "regret of player 1 'a' (total cost − complete information)"
    assert "steps until the estimate of player 2 'b' reaches θ*" in titles
    assert [t.get_text() for t in fig.axes[0].get_xticklabels()] == ["0.5", "2", "8"]
    errors = figure_estimate_error(series, sweep, symbols)
    ax = errors.axes[0]
    passive = [line for line in ax.lines if line.get_color() == model_style("passive")[0]]
    assert len(passive) == 1                                          # the same at every ratio: once
    assert "passive: the same at every weight ratio ρ2/ρ1" in ax.get_title()
    assert "one run per line" in ax.get_title() and "points" not in ax.get_title()
    assert "weight ratio ρ2/ρ1 = 2" in legend_texts(errors)
    plt.close("all")


def test_sweep_error_bars_are_the_only_spread_and_are_named():
    from matplotlib.collections import PolyCollection
    rows, _, symbols = synthetic_sweep()
    rows += [dict(r, point=r["point"] + 3, **{"regret.a": r["regret.a"] + 0.5}) for r in rows]
    fig = figure_metrics(rows, SweepConfig(grid={"ratio": [0.5, 2.0, 8.0]}), symbols)
    assert fig._suptitle.get_text() == "mean ± 1 std (error bars) over 2 points per group"
    ax = fig.axes[0]
    assert not [c for c in ax.collections if isinstance(c, PolyCollection)]
    assert any(bars for _, _, bars in [c.lines for c in ax.containers])
    plt.close("all")


BM_VALUES = {"H3 regret": {f"{tg}/{ex}": {"theta": [0.1, 0.9], "active": [5.0, -3.0], "active_std": [0.1, 0.2],
                                         "passive": [7.0, -0.3], "passive_std": [0.3, 0.1], "n": [2, 2]}
                           for tg in ("lq", "implicit") for ex in ("truth", "prior", "grid")},
             "H4 measures": {f"{tg}/{ex}": {th: {"active": {"cost": 4.0, "angle": 0.5, "belief": b},
                                                 "passive": {"cost": 5.0, "angle": 0.8, "belief": 1.0}}
                                            for th, b in (("0.3", 2.0), ("1.1", 0.5))}
                             for tg in ("lq", "implicit") for ex in ("truth", "prior", "grid")}}


def test_plot_redraws_the_belief_model_figure_with_its_h4_part(tmp_path):
    from intentdemo.figures.belief_models import figure_belief_models
    fig = figure_belief_models(BM_VALUES)
    h3 = [ax for ax in fig.axes if ax.get_title().startswith("H3")]
    h4 = [ax for ax in fig.axes if ax.get_title().startswith("H4")]
    assert len(h3) == 6 and [ax.get_title() for ax in h4] == [
        "H4: human's task cost", "H4: Σ(ψ − θ*)² of the table angle", "H4: robot's belief error Σ(μ − θ*)²"]
    ratios = {line.get_label(): list(line.get_ydata()) for line in h4[2].lines if line.get_label().startswith("θ*")}
    assert ratios == {"θ* = 0.3 rad": [2.0] * 6, "θ* = 1.1 rad": [0.5] * 6}        # active / passive
    assert [line.get_ydata()[0] for line in h4[0].lines[:2]] == [0.8, 0.8]
    plt.close("all")
    (tmp_path / "claims.json").write_text(json.dumps({"claims": [
        {"id": "BM", "figure": "belief_models.png", "values": BM_VALUES}]}))
    assert main(["plot", str(tmp_path)]) == 0 and (tmp_path / "belief_models.png").is_file()


def test_the_belief_model_claim_keeps_what_its_figure_needs(tmp_path, monkeypatch):
    from intentdemo.studies import belief_models as bm
    h3 = {tuple(k.split("/")): dict(v, game_time_s=0.1, holds=True) for k, v in BM_VALUES["H3 regret"].items()}
    h4 = {tuple(k.split("/")): {float(th): v for th, v in e.items()} | {"game_time_s": 0.1, "holds": True,
                                                                         "belief_observation": True}
          for k, e in BM_VALUES["H4 measures"].items()}
    monkeypatch.setattr(bm, "h3_table", lambda out, quick: (h3, {"count": 0, "of": 12, "diagnostics": {}}))
    monkeypatch.setattr(bm, "h4_table", lambda: h4)
    claim = bm.check_belief_models(tmp_path, quick=True)
    assert claim.figure == "belief_models.png" and (tmp_path / "belief_models.png").is_file()
    assert claim.values["H3 regret"] == BM_VALUES["H3 regret"]
    assert claim.values["H4 measures"] == BM_VALUES["H4 measures"]
