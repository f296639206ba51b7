"""The figure of ``intentdemo compare`` (comparison.png): iLQR against every NLP start."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .canvas import pyplot


def plot_comparison(c, path: Path) -> Path:
    """States, belief means and player 1's controls of a :class:`~intentdemo.studies.compare.Comparison`:
    iLQR (solid) and every converged NLP start."""
    sc, system = c.scenario, c.system
    t = np.arange(sc.horizon + 1) * sc.dt
    panels = [(q.text, q.axis_label, lambda r, k=k: r.X[:, k], t) for k, q in enumerate(sc.states)]
    for j, sl in zip(system.uncertain, system.belief_slices()):
        for a, q in enumerate(sc.intents):
            panels.append((f"{sc.players[j].name}: estimate of the {q.text}", q.axis_label,
                           lambda r, k=sl.start + a: r.X[:, k], t))
    p1 = sc.players[0]
    for k, q in enumerate(p1.controls):
        panels.append((f"{p1.name}: {q.text}", q.axis_label, lambda r, k=k: r.U[:, k], t[:-1]))
    cols = min(4, len(panels))
    rows = int(np.ceil(len(panels) / cols))
    fig, axes = pyplot().subplots(rows, cols, figsize=(3.6 * cols, 2.6 * rows), squeeze=False)
    styles = {"cold": ("#1f77b4", "--"), "warm_primal": ("#2ca02c", ":"),
              "warm_primal_dual": ("#ff910a", "-."), "passive": ("#7f7f7f", "--")}
    for ax, (title, ylabel, get, tt) in zip(axes.flat, panels):
        ax.plot(tt, get(c.ilq), color="k", lw=2.2, alpha=0.6, label=f"iLQR ({c.ilq.cost:.6g})")
        for s, r in c.nlp.items():
            if r.converged:
                color, ls = styles.get(s, ("#9467bd", ":"))
                ax.plot(tt, get(r), color=color, ls=ls, label=f"NLP {s} ({r.cost:.6g})")
        ax.set_title(title, fontsize=9)
        ax.set(xlabel="time [s]", ylabel=ylabel)
    for ax in list(axes.flat)[len(panels):]:
        ax.remove()
    axes.flat[0].legend(fontsize=7)
    fig.suptitle(f"{sc.name}: iLQR vs NLP (relative gap {c.relative_gap:.2e})")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    pyplot().close(fig)
    return path
