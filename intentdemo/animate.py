"""``intentdemo run … --animate``: a GIF of the physical motion, one panel per interaction model.

Each frame calls the scenario's ``draw(ax, x, theta, estimates, p)`` (x: state components by
name, theta: θ*_t, estimates: {uncertain player: its estimate mean}, p: the scenario's
parameters); a scenario without ``draw`` gets a plot of its first two states. The estimate and
θ* are written in each panel's title.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
from matplotlib.animation import FuncAnimation, PillowWriter

from .experiment import ExperimentResult


def _default_draw(ax, x, theta, estimates, p, trail):
    names = list(x)
    ax.plot(trail[:, 0], trail[:, 1], color="0.7")
    ax.plot([x[names[0]]], [x[names[1]]], "o")
    ax.set(xlabel=names[0], ylabel=names[1])


def animate(res: ExperimentResult, path: Path, fps: int = 10) -> Path:
    sc = res.scenario
    models = list(res.runs)
    uncertain = [p.name for p in sc.players if p.uncertain]
    fig, axes = plt.subplots(1, len(models), figsize=(4.2 * len(models), 4), squeeze=False)

    def frame(t):
        for ax, model in zip(axes[0], models):
            run = res.runs[model]
            ax.clear()
            x = dict(zip(sc.state_names, run.x[t]))
            est = {name: run.means[t, k] for k, name in enumerate(uncertain)}
            if sc.draw is not None:
                sc.draw(ax, x, run.theta_true[t], est, sc.parameters)
            else:
                _default_draw(ax, x, run.theta_true[t], est, sc.parameters, run.x[:t + 1])
            shown = ", ".join(f"{n} θ̂={v[0]:.3g}" if v.size == 1 else f"{n} θ̂={v.round(3)}"
                              for n, v in est.items())
            theta = run.theta_true[t]
            ax.set_title(f"{model}, t = {t * sc.dt:.1f} s\nθ* = "
                         f"{theta[0]:.3g}{'' if theta.size == 1 else '…'}; {shown}", fontsize=9)
        return []

    anim = FuncAnimation(fig, frame, frames=sc.horizon + 1, blit=False)
    anim.save(path, writer=PillowWriter(fps=fps), dpi=72)
    plt.close(fig)
    return path
