"""The figures of ``intentdemo reproduce``, one per hypothesis, laid out like the paper's. Each is
drawn from what the report folder keeps — ``runs/<config>/results.json``, the sweep folders'
points and the claims' values — so ``intentdemo plot REPORT_DIR`` re-draws them without solving.

* ``h1_bimanual``     — H1: the right arm's estimate over time for every ratio ρ2/ρ1, the arms'
  paths, and the left arm's control that departs most from passive (the exaggeration);
* ``h1_noise``        — H1 under actuation noise: steps to reach θ* per ratio, mean ± std over seeds;
* ``h2_lunar_lander`` — H2: the autopilot's estimate against the θ* schedule (all three models)
  and the lander's paths to the two pads;
* ``h3_regret``, ``h3_regret_noise`` — H3: every player's regret against θ* with error bars, in
  both environments;
* ``h4_furniture``    — H4: the robot's belief μ ± σ, the table angle ψ and the human's stage
  cost, for θ* = 0.3 and 1.1;
* ``h4_geometry``     — H4-belief: active/passive belief error against the robot's start;
* ``prop1``           — P1: ‖θ̂_t − θ*‖ (log scale) with the bound Π c_t, and each step's
  contraction against c_t;
* ``prop2``           — P2: player 1's cumulative cost, active minus complete information;
* ``belief_models``   — BM: H3 and H4 under every belief model (:mod:`.belief_models`);
* ``d2_navigation``   — D2: the robot's estimate of each goal component (±1σ) and its belief in
  the scene (mean and 1σ ellipses) for the grid family and the Gaussian belief, and each
  component's cumulative squared error against the swept g_y.
* ``information``     — IS: H1's steps to θ*, H3's regret in both environments and the learners'
  belief errors, one colour per pair (information structure played/assumed).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..io.results import load_results
from ..io.sweep_table import read_table, valid_rows
from .belief_models import figure_belief_models
from .canvas import null_formatter, plain_log_ticks, pyplot, save, unique_legend
from .run import PlotData, cost_panels, estimate_panel, scene_panel, state_panel
from .style import line_kw, model_style
from .sweep import counts_text, metric_panel, recorded_symbols

if TYPE_CHECKING:
    from matplotlib.figure import Figure

RUNS = "runs"      # report sub-folder holding the single runs' results folders


def _run(out: Path, config_stem: str) -> PlotData:
    return PlotData(load_results(out / RUNS / config_stem))


def _points(folder: Path, key: str) -> list[tuple[float, PlotData]]:
    """(swept value of ``key``, the point's run) of every finished point of a sweep folder."""
    found = []
    for path in sorted((folder / "points").glob("*.json")):
        if not path.name.endswith(".error.json"):
            res = load_results(path)
            found.append((res.blocks["sweep"]["values"][key], PlotData(res)))
    return sorted(found, key=lambda p: p[0])


def figure_h1(out: Path, claims: dict) -> "Figure":
    points = _points(out / "h1_bimanual_ratio_sweep", "ratio")
    ratios = [r for r, _ in points]
    colors = pyplot().get_cmap("viridis")(np.linspace(0, 0.9, len(points)))
    first = points[0][1]
    uncertain, p1 = first.uncertain[0], first.players[0]
    fig, (ax_e, ax_s, ax_u) = pyplot().subplots(1, 3, figsize=(17, 4.6))
    passive = first.models["passive"]
    for (ratio, run), color in zip(points, colors):
        ax_e.plot(run.t, np.asarray(run.models["active"].estimate[uncertain].mean)[:, 0], color=color,
                  label=f"active, ρ2/ρ1 = {ratio:g}")
    ax_e.plot(first.t, np.asarray(passive.estimate[uncertain].mean)[:, 0], **line_kw("passive"))
    ax_e.plot(first.t, first.theta[:, 0], color="k", lw=1, label="θ* (true intent)")
    ax_e.set(title=f"{uncertain}'s estimate for each ratio ρ2/ρ1", xlabel="time [s]",
             ylabel=first.intents[0].axis_label)
    unique_legend(ax_e)
    scene = first.scene()
    scene.static(ax_s, first.theta[:1])
    for (ratio, run), color in zip(points, colors):
        for X, Y in scene.bodies(run.x("active")).values():
            ax_s.plot(X, Y, color=color, lw=1.6)
    for X, Y in scene.bodies(first.x("passive")).values():
        ax_s.plot(X, Y, **(line_kw("passive") | {"label": None}))
    ax_s.set_title("paths: active for each ratio (colours as left), passive dashed", fontsize=10)
    unique_legend(ax_s, loc="lower left")
    # player 1's control component that departs most from passive at the largest ratio
    last = points[-1][1].models["active"]
    k = int(np.argmax(np.max(np.abs(np.asarray(last.u[p1]) - np.asarray(passive.u[p1])), axis=0)))
    for (ratio, run), color in zip(points, colors):
        u = np.asarray(run.models["active"].u[p1])[:, k]
        ax_u.step(run.t, np.append(u, u[-1]), where="post", color=color, label=f"ρ2/ρ1 = {ratio:g}")
    u = np.asarray(passive.u[p1])[:, k]
    ax_u.step(first.t, np.append(u, u[-1]), where="post", **line_kw("passive"))
    q = first.controls[p1][k]
    ax_u.set(title=f"{p1}: {q.text}, its control departing most from passive", xlabel="time [s]",
             ylabel=q.axis_label)
    unique_legend(ax_u)
    fig.suptitle(f"H1 ({first.name}): ratios {', '.join(f'{r:g}' for r in ratios)}", fontsize=11)
    return fig


def figure_h1_noise(out: Path, claims: dict) -> "Figure":
    v = claims["H1-noise"]
    fig, ax = pyplot().subplots(figsize=(6.5, 4.0))
    for m in ("active", "passive"):
        ax.errorbar(v["ratio"], v[f"{m}_mean"], yerr=v[f"{m}_std"], fmt="o", capsize=3,
                    **line_kw(m))
    ax.set(xscale="log", xlabel="weight ratio ρ2/ρ1", ylabel="steps until θ̂ reaches θ* (10 %)",
           title="H1 under actuation noise: mean ± std over the seeds\nruns that never reached "
                 f"θ* (counted as T + 1 steps): {v['never_reached']}")
    ax.set_xticks(v["ratio"], [f"{r:g}" for r in v["ratio"]])
    ax.xaxis.set_minor_formatter(null_formatter())
    ax.legend(fontsize=8)
    return fig


def figure_h2(out: Path, claims: dict) -> "Figure":
    run = _run(out, "h2_lunar_lander")
    fig, (ax_e, ax_s) = pyplot().subplots(1, 2, figsize=(14, 4.8))
    estimate_panel(ax_e, run, run.uncertain[0], 0, complete=True)
    ax_e.set_title(f"{ax_e.get_title()}\n{run.schedule_text()}", fontsize=10)
    scene_panel(ax_s, run)
    return fig


def _h3(out: Path, noise: bool) -> "Figure":
    folders = sorted(p for p in out.glob("h3_*_regret" + ("_noise" if noise else "")) if p.is_dir())
    sweeps = [(f, read_table(f / "sweep.csv", numbers=True)) for f in folders]
    players = [[c.removeprefix("regret.") for c in dict.fromkeys(k for r in rows for k in r)
                if c.startswith("regret.")] for _, rows in sweeps]
    cols = max(len(p) for p in players)
    fig, axes = pyplot().subplots(len(sweeps), cols, figsize=(5.2 * cols, 3.9 * len(sweeps)), squeeze=False)
    for row, ((folder, rows), names) in enumerate(zip(sweeps, players)):
        ok = valid_rows([r for r in rows if r["status"] == "ok"])[0]   # the claim's points
        env = folder.name.removeprefix("h3_").split("_regret")[0].replace("_", " ")
        for k, player in enumerate(names):
            ax = axes[row, k]
            metric_panel(ax, ok, f"regret.{player}", "parameters.theta", recorded_symbols(folder),
                         [], models=("active", "passive"))
            ax.axhline(0, color="0.5", lw=0.8)
            ax.set_title(f"{env}: {ax.get_title()}\n{counts_text(ok, 'parameters.theta', False)}",
                         fontsize=9)
        for ax in axes[row, len(names):]:
            ax.remove()
    fig.suptitle("H3: regret against θ* (a row per environment, a panel per player; error bars: "
                 "± 1 std over a θ*'s points)" + (" under actuation noise" if noise else ""), fontsize=11)
    return fig


def figure_h3(out: Path, claims: dict) -> "Figure":
    return _h3(out, noise=False)


def figure_h3_noise(out: Path, claims: dict) -> "Figure":
    return _h3(out, noise=True)


def figure_h4(out: Path, claims: dict) -> "Figure":
    thetas = ("0.3", "1.1")
    fig, axes = pyplot().subplots(3, len(thetas), figsize=(7.8 * len(thetas), 9.0), squeeze=False)
    for col, th in enumerate(thetas):
        run = _run(out, f"h4_furniture_theta_{th}")
        player, p1 = run.uncertain[0], run.players[0]
        estimate_panel(axes[0, col], run, player, 0)
        angle = next(k for k, q in enumerate(run.states) if q.name == "psi")
        state_panel(axes[1, col], run, angle)
        axes[1, col].step(run.t, run.theta[:, 0], where="post", color="k", lw=1, label="θ*")  # in the limits
        unique_legend(axes[1, col])
        cost_panels(None, axes[2, col], run, p1)     # H4's task cost: the sum
        for ax in axes[:, col]:
            ax.set_title(f"θ* = {th} rad: {ax.get_title()}", fontsize=9)
    fig.suptitle("H4 (furniture, ρ2 = 0): belief, table angle and the human's task cost", fontsize=11)
    return fig



def figure_h4_geometry(out: Path, claims: dict) -> "Figure":
    v = claims["H4-belief"]
    s, x0 = v["sensitivity"], v["robot start p^R_0"]
    fig, ax = pyplot().subplots(figsize=(6.0, 3.8))
    for th, color in (("0.3", "#1f77b4"), ("1.1", "#d62728")):
        ax.plot(s["p^R_y0"], s[f"active/passive θ*={th}"], "o-", color=color, label=f"θ* = {th} rad")
    ax.axhline(1, color="k", lw=0.8)
    ax.axvline(x0[1], color="0.5", ls=":", label="the H4 configs' start")
    ax.set(yscale="log", xlabel=f"robot start $p^R_{{y,0}}$ [m] ($p^R_{{x,0}}$ = {x0[0]:g} m)",
           ylabel="Σ(μ − θ*)²: active / passive", title="H4 belief error ratio: above 1 = active slower")
    plain_log_ticks(ax.yaxis)
    ax.legend(fontsize=8)
    return fig


def _errors(run: PlotData, model: str) -> np.ndarray:
    r = run.models[model]
    return np.linalg.norm(np.asarray(r.estimate[run.uncertain[0]].mean) - run.theta, axis=1)


def figure_prop1(out: Path, claims: dict) -> "Figure":
    run, c = _run(out, "prop1_lunar_lander"), np.asarray(claims["P1"]["c_t"], float)
    fig, (ax_e, ax_r) = pyplot().subplots(1, 2, figsize=(12.5, 4.0))
    passive = _errors(run, "passive")
    floor = 1e-16 * passive[0]          # errors below this are rounding: drawn at the floor
    ax_e.semilogy(run.t, passive[0] * np.concatenate([[1], np.cumprod(c)]), color="k", lw=5,
                  alpha=0.25, label="bound ‖θ̂₀ − θ*‖ Πₜ cₜ")
    for model in run.models:
        ax_e.semilogy(run.t, np.maximum(_errors(run, model), floor), **line_kw(model), lw=1.8)
    ax_e.axhline(floor, color="0.6", lw=0.8, ls=":", label="rounding level 10⁻¹⁶ ‖θ̂₀ − θ*‖")
    ax_e.set(xlabel="time [s]", ylabel=f"‖θ̂ − θ*‖ [{run.intents[0].unit}]",
             title="Prop. 1 (ρ1 = 0): estimate error; passive plays π¹(x; θ*), the proof's policy")
    ax_e.legend(fontsize=8, loc="center right")      # the empty region between the curves
    steps = run.t[:-1]
    for model in run.models:
        e = _errors(run, model)
        keep = e[:-1] > 1e-9 * e[0]
        ax_r.plot(steps[keep], e[1:][keep] / e[:-1][keep], "o", ms=3.5, **line_kw(model))
    ax_r.plot(steps, c, color="k", lw=5, alpha=0.25,
              label=r"$c_t = \sigma_{\max}(I - 2\alpha K_\theta^\top K_\theta)$")
    ax_r.set(xlabel="time [s]", ylabel=r"$\|e_{t+1}\| \,/\, \|e_t\|$",
             title=r"contraction per step against the bound $c_t$")
    ax_r.legend(fontsize=8)
    return fig


def figure_prop2(out: Path, claims: dict) -> "Figure":
    run = _run(out, "prop2_lunar_lander")
    p1 = run.players[0]
    cost = {m: np.asarray(r.stage_cost[p1]) for m, r in run.models.items()}
    diff = np.cumsum(cost["active"] - cost["complete"])
    total = cost["complete"].sum()
    fig, (ax_d, ax_c) = pyplot().subplots(1, 2, figsize=(12.5, 4.0))
    ax_d.plot(run.t, diff, color=model_style("active")[0], lw=1.8,
              label=f"active − complete: {diff[-1]:.4g} ({100 * diff[-1] / abs(total):+.2f} % of {total:.5g})")
    ax_d.axhline(0, color=model_style("complete")[0], ls=":", label="complete information (0)")
    ax_d.set(xlabel="time [s]", ylabel="cumulative cost: active − complete",
             title=f"Prop. 2 (ρ2 = 0, θ̂₀ = θ*): {p1}'s cumulative cost difference")
    ax_d.legend(fontsize=8)
    cost_panels(ax_c, None, run, p1)
    ax_c.set_yscale("symlog", linthresh=1e-3)
    return fig


PAIR_COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd")


def figure_information(out: Path, claims: dict) -> "Figure":
    """From the IS claim's values: per pair played/assumed (a colour each; active solid, passive
    dashed) the right arm's steps to θ* against the ratio (H1), player 1's mean regret against θ*
    in both H3 environments, and the passive learners' belief error per hypothesis (bars)."""
    v = claims["IS"]
    h1, h3 = v["H1 steps to θ* per ratio"], v["H3 player 1's mean regret per θ*"]
    errors = v["belief error Σ‖θ̂ − θ*‖² (active, passive)"]
    pairs = [k for k in h1 if k != "ratio"]
    fig, axes = pyplot().subplots(1, 2 + len(h3), figsize=(5.0 * (2 + len(h3)), 4.2))
    for k, pair in enumerate(pairs):
        color = PAIR_COLORS[k % len(PAIR_COLORS)]
        for model in ("active", "passive"):
            style = {"color": color, "ls": model_style(model)[1], "marker": "o", "ms": 3}
            steps = [np.nan if s is None else s for s in h1[pair][model]]
            axes[0].plot(h1["ratio"], steps, label=f"{model}: {pair}", **style)
            for ax, (env, table) in zip(axes[1:], h3.items()):
                ax.plot(table["theta"], table[pair][model], **style)
    axes[0].set(xscale="log", xlabel="ratio ρ2/ρ1", ylabel="steps to reach θ* (right arm)",
                title="H1 (bimanual)")
    axes[0].set_xticks(h1["ratio"])
    plain_log_ticks(axes[0].xaxis)
    axes[0].legend(fontsize=7)
    for ax, env in zip(axes[1:], h3):
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set(xlabel="θ*", ylabel="player 1's mean regret", title=f"H3 ({env})")
    hypotheses = list(errors[pairs[0]])
    width = 0.8 / len(pairs)
    for k, pair in enumerate(pairs):
        axes[-1].bar(np.arange(len(hypotheses)) + (k - (len(pairs) - 1) / 2) * width,
                     [errors[pair][h][1] for h in hypotheses], width,
                     color=PAIR_COLORS[k % len(PAIR_COLORS)], label=pair)
    axes[-1].set_xticks(np.arange(len(hypotheses)), hypotheses, rotation=30, fontsize=7)
    axes[-1].set(yscale="log", xlabel="hypothesis", ylabel="passive Σ‖θ̂ − θ*‖²",
                 title="learners' belief error")
    plain_log_ticks(axes[-1].yaxis)
    axes[-1].legend(fontsize=7, title="played/assumed", title_fontsize=7)
    fig.suptitle("Information structures: feedback or open-loop Nash, played/assumed by the "
                 "learners", fontsize=11)
    return fig


def figure_d2(out: Path, claims: dict) -> "Figure":
    points = [run for _, run in _points(out / "d2_navigation_expansions", "solver.game.expansion")
              if run.results.blocks["sweep"]["values"] == {"solver.game.expansion": "grid",
                                                           "parameters.estimator": "gaussian"}]
    run = points[0]
    fig, axes = pyplot().subplots(2, 2, figsize=(14, 9.5))
    for a in range(2):
        estimate_panel(axes[0, a], run, run.uncertain[0], a, complete=True)
    axes[0, 0].set_title(f"{axes[0, 0].get_title()}\n{run.schedule_text()} (grid family)", fontsize=10)
    scene_panel(axes[1, 0], run)
    rows = valid_rows(read_table(out / "d2_navigation_goal_sweep" / "sweep.csv", numbers=True))[0]
    key = "parameters.theta[1]"
    ax = axes[1, 1]
    for model in ("active", "passive"):
        mine = sorted((r for r in rows if r["model"] == model), key=lambda r: r[key])
        for q, marker in (("gx", "o"), ("gy", "s")):
            kw = line_kw(model)
            ax.plot([r[key] for r in mine], [r[f"cumulative_squared_error.robot.{q}"] for r in mine],
                    marker=marker, **(kw | {"label": f"{kw['label']}: goal {q[1]}"}))
    ax.set(xlabel="the person's goal g_y [m] (g_x = 4 m, constant θ*)",
           ylabel="Σ_t (θ̂_a − θ*_a)²", title="robot's cumulative squared estimate error per component")
    ax.legend(fontsize=8)
    return fig


FIGURES = {"h1_bimanual": figure_h1, "h1_noise": figure_h1_noise, "h2_lunar_lander": figure_h2,
           "h3_regret": figure_h3, "h3_regret_noise": figure_h3_noise, "h4_furniture": figure_h4,
           "h4_geometry": figure_h4_geometry, "prop1": figure_prop1, "prop2": figure_prop2,
           "belief_models": lambda out, claims: figure_belief_models(claims["BM"]),
           "d2_navigation": figure_d2, "information": figure_information}


def draw(name: str, out: Path, claims: dict | None = None, fmt: str = "png") -> str:
    """Draw figure ``name`` from what ``out`` keeps (``claims``: {claim id: values} it needs);
    returns its file name."""
    path = save(FIGURES[name](Path(out), claims or {}), Path(out) / f"{name}.{fmt}")
    return path.name


def replot(out: Path, fmt: str = "png") -> list[Path]:
    """Re-draw every figure a report's claims.json names, from the report folder alone."""
    out = Path(out)
    claims = json.loads((out / "claims.json").read_text())["claims"]
    values = {c["id"]: c["values"] for c in claims}
    names = dict.fromkeys(Path(c["figure"]).stem for c in claims if c.get("figure"))
    return [out / draw(name, out, values, fmt) for name in names if name in FIGURES]
