"""The figure of ``intentdemo compare`` (comparison.png): iLQR against every NLP start."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .canvas import pyplot, save


def plot_comparison(c, path: Path) -> Path:
    """States, belief means and player 1's controls of a :class:`~intentdemo.studies.compare.Comparison`:
    iLQR (solid) and every converged NLP start, one line per distinct solution (:func:`coinciding`:
    starts that reach the same trajectory share a line and a legend entry that counts them)."""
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
    solutions = {"iLQR": c.ilq} | {s: r for s, r in c.nlp.items() if r.converged}
    groups = coinciding(solutions)
    for ax, (title, ylabel, get, tt) in zip(axes.flat, panels):
        for names in groups:
            r = solutions[names[0]]
            if names[0] == "iLQR":
                kw = dict(color="k", lw=2.2, alpha=0.6)
            else:
                color, ls = styles.get(names[0], ("#9467bd", ":"))
                kw = dict(color=color, ls=ls)
            ax.plot(tt, get(r), label=group_label(names, r.cost), **kw)
        ax.set_title(title, fontsize=9)
        ax.set(xlabel="time [s]", ylabel=ylabel)
    for ax in list(axes.flat)[len(panels):]:
        ax.remove()
    fig.suptitle(f"{sc.name}: iLQR vs NLP (relative gap {c.relative_gap:.2e}); one line per "
                 "distinct solution")
    fig.tight_layout()
    fig.legend(*axes.flat[0].get_legend_handles_labels(), loc="upper center", fontsize=8,
               bbox_to_anchor=(0.5, 0.0), ncol=min(3, len(groups)))     # below the panels, covering none
    return save(fig, path)


#: solutions whose states and controls differ by less than this × (1 + their largest magnitude)
#: are one line of the figure (they coincide to far below a pixel)
COINCIDE = 1e-6


def coinciding(solutions: dict) -> list[list[str]]:
    """The names of ``solutions`` (each with X, U) grouped by coinciding trajectories, in order."""
    groups: list[list[str]] = []
    for name, r in solutions.items():
        for g in groups:
            ref = solutions[g[0]]
            scale = 1.0 + max(np.max(np.abs(ref.X)), np.max(np.abs(ref.U)))
            if max(np.max(np.abs(r.X - ref.X)), np.max(np.abs(r.U - ref.U))) <= COINCIDE * scale:
                g.append(name)
                break
        else:
            groups.append([name])
    return groups


def group_label(names: list[str], cost: float) -> str:
    """The legend entry of one line: who found it and its objective, e.g. 'iLQR and NLP from 7
    starts: one solution, J = 8002.32' (the starts listed when three or fewer)."""
    starts = [n for n in names if n != "iLQR"]
    listed = f" ({', '.join(starts)})" if len(starts) <= 3 else ""
    who = (["iLQR"] if "iLQR" in names else []) + (
        [f"NLP from {len(starts)} starts{listed}" if len(starts) > 1 else f"NLP {starts[0]}"]
        if starts else [])
    return " and ".join(who) + (": one solution" if len(names) > 1 else "") + f", J = {cost:.6g}"
