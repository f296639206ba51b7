"""``intentdemo run … --animate``: a GIF of the physical motion, one panel per interaction model.

Drawn from the run's results alone (:class:`~intentdemo.io.results.Results`), through the
scenario's scene hooks (:mod:`.scene`):
every frame draws the static scene for θ*_t, each body's path so far (a trail in the model's
colour) and the bodies at t (``draw``). Each panel's title names the model, t, every component
of θ*_t with its unit and the uncertain players' estimates; one legend below the panels.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io.results import Results
from .canvas import pyplot
from .run import PlotData
from .style import model_style


def _estimate_text(run: PlotData, estimates: dict) -> str:
    units = {q.unit for q in run.intents}
    unit = f" {units.pop()}" if len(units) == 1 and "" not in units else ""
    parts = [f"{p} {v[0]:.3g}" if v.size == 1 else f"{p} ({', '.join(f'{c:.3g}' for c in v)})"
             for p, v in estimates.items()]
    return f"θ̂: {'; '.join(parts)}{unit}" if parts else ""


def animate(results: Results, path: Path, fps: int = 10) -> Path:
    """Write the GIF of one run to ``path``."""
    run = PlotData(results)
    scene = run.scene()
    models = list(run.models)
    paths = {m: {b: (np.broadcast_to(X, run.theta.shape[:1]), np.broadcast_to(Y, run.theta.shape[:1]))
                 for b, (X, Y) in scene.bodies(run.x(m)).items()} for m in models}
    fig, axes = pyplot().subplots(1, len(models), figsize=(5.2 * len(models), 5.6), squeeze=False)

    def frame(t):
        for ax, model in zip(axes[0], models):
            r = run.models[model]
            ax.clear()
            theta = run.theta[t]
            scene.static(ax, theta[None])
            color, _, label = model_style(model)
            for X, Y in paths[model].values():
                ax.plot(X[:t + 1], Y[:t + 1], color=color, lw=2.2, alpha=0.85, label=f"path: {label}")
            x = {q.name: float(r.x[t, k]) for k, q in enumerate(run.states)}
            est = {p: np.asarray(e.mean)[t] for p, e in r.estimate.items()}
            scene.draw(ax, x, theta, est)
            ax.set_title(f"{label}, {run.step_text(t)}\nθ*: {run.theta_text(theta)}\n"
                         f"{_estimate_text(run, est)}", fontsize=10)
        if not fig.legends:
            labelled = {}
            for ax in axes[0]:
                labelled.update(zip(*reversed(ax.get_legend_handles_labels())))
            fig.legend(labelled.values(), labelled.keys(), loc="lower center", fontsize=9,
                       ncol=min(4, len(labelled)), frameon=False)
            rows = -(-len(labelled) // 4)
            fig.subplots_adjust(left=0.06, right=0.98, top=0.83, bottom=0.12 + 0.04 * rows,
                                wspace=0.25)
        return []

    from matplotlib.animation import FuncAnimation, PillowWriter   # (matplotlib: loaded lazily)
    anim = FuncAnimation(fig, frame, frames=len(run.theta), blit=False)
    anim.save(path, writer=PillowWriter(fps=fps), dpi=80)
    pyplot().close(fig)
    return path
