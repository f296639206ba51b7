"""The figures of one run, drawn from its results alone (:class:`~intentdemo.io.results.Results`,
as :func:`~intentdemo.io.results.load_results` reads a results.json back; no solve):

* ``scene``      — the x–y scene (:mod:`.scene`) with every model's paths, markers every k steps
  and at the θ* switches;
* ``trajectory`` — every state component over time;
* ``controls``   — every player's controls over time (held over each ΔT);
* ``estimates``  — each uncertain player's estimate of every θ component against θ*_t, with a
  ±1σ band (σ = √Σ_aa) for Gaussian beliefs;
* ``costs``      — stage cost cⁱ_t (terminal cost at T) and cumulative cost per player.

Axes carry the scenario's labels and units (``sc.state("px", unit="m")``), and every model keeps
one colour and line style in every figure (:func:`model_style`), sweeps and animations included.
``intentdemo run`` and ``intentdemo plot RUN_DIR`` both call :func:`plot_run`.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..io.results import Results
from ..io.runs import schedule_segments
from ..model.interaction import informed
from ..model.scenario import Quantity
from .canvas import OUTSIDE, ellipse, legend_line, pyplot, save, unique_legend
from .scene import Scene, scene_of
from .style import TIME, band_kw, line_kw, model_style

if TYPE_CHECKING:
    from matplotlib.figure import Figure


class PlotData:
    """A run's results (:class:`~intentdemo.io.results.Results`: typed runs and the file's blocks) with the
    units and labels of its symbols (``scenario.symbols``; the names for files without them)."""

    def __init__(self, results: Results):
        sc = results.scenario
        self.results, self.name, self.dt = results, sc["name"], sc["dt"]
        self.players, self.uncertain = sc["players"], sc["uncertain_players"]
        sym = sc.get("symbols") or {}
        self.states = [Quantity.from_dict(q) for q in sym.get("state", [])] or \
            [Quantity(n) for n in sc["state_names"]]
        self.intents = [Quantity.from_dict(q) for q in sym.get("intent", [])] or \
            [Quantity(n) for n in sc["theta_names"]]
        self.controls = {p: [Quantity.from_dict(q) for q in sym.get("controls", {}).get(p, [])]
                         or [Quantity(n) for n in sc["controls"][p]] for p in self.players}
        self.models = results.runs

    def scene(self) -> Scene:
        sc = self.results.scenario
        return scene_of(sc["source"] or sc["name"], self.states, sc["parameters"], self.intents)

    def x(self, model: str) -> dict[str, np.ndarray]:
        """The model's state paths by name."""
        X = np.asarray(self.models[model].x)
        return {q.name: X[:, k] for k, q in enumerate(self.states)}

    @property
    def t(self) -> np.ndarray:
        return next(iter(self.models.values())).t

    @property
    def theta(self) -> np.ndarray:
        """θ*_t, (T+1, d) (the same in every model)."""
        return np.asarray(next(iter(self.models.values())).theta_true)

    def theta_text(self, theta: np.ndarray) -> str:
        """θ* in words with units, every component: 'landing target = 25 m'."""
        return ", ".join(f"{q.text} = {v:.3g}{' ' + q.unit if q.unit else ''}"
                         for q, v in zip(self.intents, np.atleast_1d(theta)))

    def step_text(self, t: int) -> str:
        """Step t with its time, as configs count (a step) and the time axes show (seconds):
        'step 20 (4 s)'."""
        return f"step {t} ({t * self.dt:.3g} s)"

    def schedule_text(self) -> str:
        """The θ* schedule in words: one value, or each value with the step it starts at."""
        segs = schedule_segments(self.theta)
        if len(segs) == 1:
            return f"θ*: {self.theta_text(self.theta[0])}"
        return "θ*: " + "; ".join(self.theta_text(self.theta[a]) + (f" from {self.step_text(a)}" if a else "")
                                  for a, _ in segs)


#: the marker of each body's start in the scene (first body, second, …)
START_MARKERS = ("s", "^", "D", "v", "P")


def _grid(rows: int, cols: int, w: float, h: float):
    fig, axes = pyplot().subplots(rows, cols, figsize=(w * cols, h * rows), squeeze=False)
    return fig, axes


def _hide_unused(axes, used: int) -> None:
    for ax in list(axes.flat)[used:]:
        ax.remove()


# -- panels (one axes each; the reproduce figures compose them too) --------------------------------
def scene_panel(ax, run: PlotData, markers: int = 10, legend_outside: bool = True) -> None:
    """The x–y scene: the static scene, every model's paths of every body, a dot every k steps
    (k chosen for about ``markers`` dots per path) and, where the scenario has a ``pose`` hook,
    the bodies' pose there too (the furniture's table), a star at every θ* switch and a marker at
    t = 0, one shape per body, which the legend names (no text over the paths)."""
    scene = run.scene()
    scene.static(ax, np.unique(run.theta, axis=0))
    T = len(run.theta) - 1
    k = max(1, T // markers)
    switches = [a for a, _ in schedule_segments(run.theta)][1:]
    bodies = []
    for model in run.models:
        color, ls, _ = model_style(model)
        x = run.x(model)
        for t in range(0, T + 1, k):
            scene.pose(ax, {name: values[t] for name, values in x.items()}, color)
        for b, (body, (X, Y)) in enumerate(scene.bodies(x).items()):
            X, Y = np.broadcast_to(X, (T + 1,)), np.broadcast_to(Y, (T + 1,))
            ax.plot(X, Y, color=color, ls=ls, lw=1.8)
            ax.plot(X[::k], Y[::k], "o", color=color, ms=3.5)
            ax.plot(X[:1], Y[:1], START_MARKERS[b % len(START_MARKERS)], color=color, ms=6)
            for s in switches:
                ax.plot(X[s], Y[s], "*", color=color, mec="k", ms=14, zorder=5)
            bodies += [body] if body not in bodies else []
    if scene.intent_plane is not None:
        estimates_in_scene(ax, run, scene.intent_plane, [0, *switches, T])
    handles = [legend_line(color=model_style(m)[0], ls=model_style(m)[1], lw=1.8,
                      label=model_style(m)[2]) for m in run.models]
    handles += [legend_line(ls="", marker=START_MARKERS[b % len(START_MARKERS)], color="0.3",
                            label=f"start of the {body} (t = 0)" if body else "start (t = 0)")
                for b, body in enumerate(bodies)]
    handles += [legend_line(ls="-" if scene.pose_hook else "", marker="o", ms=3.5, color="0.3", lw=0.8,
                            label=f"every {k} steps ({k * run.dt:.3g} s)"
                            + (": position and pose" if scene.pose_hook else ""))]
    handles += [legend_line(ls="", marker="*", ms=12, color="0.5", mec="k",
                       label="θ* switch at " + ", ".join(run.step_text(s) for s in switches))
                ] if switches else []
    scene_handles, scene_labels = ax.get_legend_handles_labels()
    place = dict(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0) if legend_outside \
        else dict(loc="best")
    ax.legend(handles + scene_handles, [h.get_label() for h in handles] + scene_labels,
              fontsize=8, **place)
    ax.set_title(f"{run.name}: paths in the plane\n{run.schedule_text()}", fontsize=10)


def estimates_in_scene(ax, run: PlotData, plane: tuple[int, int], times: list[int]) -> None:
    """Where θ is a position in the scene: every learning model's estimate path of each uncertain
    player (thin, the model's colour) and, for a Gaussian belief, its 1σ ellipses at ``times``
    (t = 0, the θ* switches, T), each with its mean as a dot."""
    a, b = plane
    for model, r in run.models.items():
        if informed(model):
            continue
        color = model_style(model)[0]
        for player in run.uncertain:
            est = r.estimate[player]
            mean = np.asarray(est.mean)
            ax.plot(mean[:, a], mean[:, b], color=color, lw=0.9, alpha=0.7)
            ax.plot(mean[times, a], mean[times, b], ".", color=color, ms=6)
            if est.cov is None:
                continue
            for t in times:
                cov = np.asarray(est.cov[t])[np.ix_([a, b], [a, b])]
                ax.add_patch(ellipse(mean[t, [a, b]], cov, fill=False, ec=color, lw=1.0,
                                     ls=model_style(model)[1], alpha=0.8))
    gaussian = any(r.estimate[p].cov is not None for r in run.models.values() for p in run.uncertain)
    ax.plot([], [], color="0.3", lw=0.9, label=("estimate" + (" and 1σ" if gaussian else "") + " at t = "
                                                + ", ".join(f"{t * run.dt:.3g}" for t in times) + " s"))


def state_panel(ax, run: PlotData, k: int) -> None:
    """State component k over time, one line per model."""
    q = run.states[k]
    for model, r in run.models.items():
        ax.plot(r.t, np.asarray(r.x)[:, k], **line_kw(model))
    ax.set(title=q.text, xlabel=TIME, ylabel=q.axis_label)


def control_panel(ax, run: PlotData, player: str, k: int) -> None:
    """Control k of ``player`` over time (held over its ΔT: a step plot), one line per model."""
    q = run.controls[player][k]
    for model, r in run.models.items():
        u = np.asarray(r.u[player])[:, k]
        ax.step(r.t, np.append(u, u[-1]), where="post", **line_kw(model))
    ax.set(title=f"{player}: {q.text}", xlabel=TIME, ylabel=q.axis_label)


def estimate_panel(ax, run: PlotData, player: str, a: int, complete: bool = False) -> None:
    """``player``'s estimate of θ component a (mean ± 1σ, σ = √Σ_aa, for Gaussian beliefs)
    against θ*_t; an informed model's (complete's) estimate is θ* itself, drawn only with
    ``complete``."""
    q = run.intents[a]
    gaussian = any(r.estimate[player].cov is not None for r in run.models.values())
    bands = 0
    for model, r in run.models.items():
        if informed(model) and not complete:
            continue
        est = r.estimate[player]
        mean = np.asarray(est.mean)[:, a]
        ax.plot(r.t, mean, **line_kw(model))
        if est.cov is not None:
            std = np.sqrt(np.maximum(est.cov[:, a, a], 0.0))
            ax.fill_between(r.t, mean - std, mean + std, **band_kw(model, bands))
            bands += 1
    ax.step(run.t, run.theta[:, a], where="post", color="k", lw=1.0, label="θ* (true intent)",
            zorder=1)
    kind = "belief mean ± 1σ" if gaussian else "point estimate"
    ax.set(title=f"{player}'s estimate of the {q.text} ({kind})", xlabel=TIME, ylabel=q.axis_label)
    unique_legend(ax, **(OUTSIDE if bands else {}))      # a legend inside would cover the bands


def cost_panels(ax_stage, ax_cumulative, run: PlotData, player: str) -> None:
    """``player``'s stage cost cⁱ(x_t, u_t; θ*_t) over time with the terminal cost at T as a dot,
    and its cumulative cost Σ_{s≤t} cⁱ_s (the last value, the total, in the legend); either axes
    may be None."""
    for model, r in run.models.items():
        c, t = np.asarray(r.stage_cost[player]), r.t
        kw = line_kw(model)
        if ax_stage is not None:
            ax_stage.plot(t[:-1], c[:-1], **kw)
            ax_stage.plot(t[-1:], c[-1:], "o", color=kw["color"])
        if ax_cumulative is not None:
            ax_cumulative.plot(t, np.cumsum(c), **(kw | {"label": f"{kw['label']}: total {c.sum():.5g}"}))
    if ax_stage is not None:
        ax_stage.set(title=f"{player}: stage cost (dot: terminal cost at T)", xlabel=TIME,
                     ylabel="stage cost cⁱ")
        unique_legend(ax_stage)
    if ax_cumulative is not None:
        ax_cumulative.set(title=f"{player}: cumulative cost (total in the legend)", xlabel=TIME,
                          ylabel="cumulative cost Σ cⁱ")
        unique_legend(ax_cumulative)


# -- the figures -------------------------------------------------------------------------------
def figure_scene(run: PlotData) -> "Figure":
    """The x–y scene with every model's paths (:func:`scene_panel`)."""
    fig, ax = pyplot().subplots(figsize=(7.5, 5.5))
    scene_panel(ax, run)
    return fig


def figure_trajectory(run: PlotData) -> "Figure":
    """Every state component over time, one panel each, one line per model."""
    n = len(run.states)
    cols = min(4, n)
    fig, axes = _grid(-(-n // cols), cols, 3.8, 2.8)
    for k in range(n):
        state_panel(axes.flat[k], run, k)
    _hide_unused(axes, n)
    unique_legend(axes.flat[0])
    fig.suptitle(f"{run.name}: states over time ({run.schedule_text()})", fontsize=10)
    return fig


def figure_controls(run: PlotData) -> "Figure":
    """Every player's controls over time, one row per player."""
    cols = max(len(c) for c in run.controls.values())
    fig, axes = _grid(len(run.players), cols, 4.6, 2.6)
    for i, player in enumerate(run.players):
        for k in range(len(run.controls[player])):
            control_panel(axes[i, k], run, player, k)
        for ax in axes[i, len(run.controls[player]):]:
            ax.remove()
    unique_legend(axes[0, 0])
    fig.suptitle(f"{run.name}: controls over time", fontsize=10)
    return fig


def figure_estimates(run: PlotData) -> "Figure | None":
    """Each uncertain player's estimate of every θ component against θ*_t (:func:`estimate_panel`)."""
    if not run.uncertain:
        return None
    gaussian = any(e.cov is not None for r in run.models.values() for e in r.estimate.values())
    fig, axes = _grid(len(run.uncertain), len(run.intents), 8.4 if gaussian else 6.0, 3.0)  # legend outside
    for j, player in enumerate(run.uncertain):
        for a in range(len(run.intents)):
            estimate_panel(axes[j, a], run, player, a)
    return fig


def figure_costs(run: PlotData) -> "Figure":
    """Stage and cumulative cost of every player (:func:`cost_panels`)."""
    fig, axes = _grid(2, len(run.players), 4.8, 2.9)
    for i, player in enumerate(run.players):
        cost_panels(axes[0, i], axes[1, i], run, player)
    return fig


RUN_FIGURES = {"scene": figure_scene, "trajectory": figure_trajectory, "controls": figure_controls,
               "estimates": figure_estimates, "costs": figure_costs}


def run_figures(results: Results) -> dict[str, "Figure"]:
    """Every figure of one run; a figure with nothing to show is left out (all of them for a
    result without closed loops: a game that did not converge)."""
    if not results.runs:
        return {}
    run = PlotData(results)
    figures = {name: make(run) for name, make in RUN_FIGURES.items()}
    return {name: fig for name, fig in figures.items() if fig is not None}


def plot_run(results: Results, out: Path, fmt: str = "png") -> list[Path]:
    """Write every figure of one run into ``out`` as ``<name>.<fmt>``."""
    return [save(fig, Path(out) / f"{name}.{fmt}") for name, fig in run_figures(results).items()]
