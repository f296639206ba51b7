"""The figure of reproduce's belief-model check (belief_models.png), drawn from the claim's values
alone (claims.json's ``BM`` entry: ``H3 regret`` and ``H4 measures``), so ``intentdemo plot
REPORT_DIR`` re-draws it:

* top, H3 — player 1's regret against θ* (mean ± 1 std over the starts: error bars) under active
  and passive, one panel per belief model (rows: θ-gains, columns: family expansions);
* bottom, H4 — active / passive of the human's task cost, of Σ(ψ − θ*)² and of the robot's belief
  error Σ(μ − θ*)² per belief model at both θ* (below 1: active lower), the verdicts' quantities.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .canvas import OUTSIDE, pyplot
from .style import line_kw

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: H4's quantities: claims.json key → what the panel says
H4_MEASURES = {"cost": "human's task cost", "angle": "Σ(ψ − θ*)² of the table angle",
               "belief": "robot's belief error Σ(μ − θ*)²"}
THETA_COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd")


def figure_belief_models(values: dict) -> "Figure":
    """The figure of the module doc from the ``BM`` claim's values."""
    h3, h4 = values["H3 regret"], values["H4 measures"]
    gains = list(dict.fromkeys(name.split("/")[0] for name in h3))
    expansions = list(dict.fromkeys(name.split("/")[1] for name in h3))
    cols = max(len(expansions), len(H4_MEASURES))
    fig, axes = pyplot().subplots(len(gains) + 1, cols, figsize=(13, 3.4 * (len(gains) + 1) + 0.6),
                                  squeeze=False)
    first = axes[0, 0]
    for name, e in h3.items():
        tg, ex = name.split("/")
        ax = axes[gains.index(tg), expansions.index(ex)]
        if ax is not first:
            ax.sharex(first), ax.sharey(first)
        for model in ("active", "passive"):
            ax.errorbar(e["theta"], e[model], e[f"{model}_std"], marker="o", capsize=2, **line_kw(model))
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_title(f"H3: θ-gain {tg}, expansion {ex}", fontsize=9)
        ax.set(xlabel="θ*: target lane (lateral position) [m]", ylabel="player 1's regret")
    first.legend(fontsize=8, title="error bars: ± 1 std over the starts", title_fontsize=7)
    for ax in [*axes[:-1, len(expansions):].flat, *axes[-1, len(H4_MEASURES):]]:
        ax.remove()
    names = list(h4)
    x = np.arange(len(names))
    thetas = list(next(iter(h4.values())))
    for k, (measure, what) in enumerate(H4_MEASURES.items()):
        ax = axes[-1, k]
        for c, th in enumerate(thetas):
            ratio = [h4[n][th]["active"][measure] / h4[n][th]["passive"][measure] for n in names]
            ax.plot(x + 0.12 * (c - (len(thetas) - 1) / 2), ratio, "o", color=THETA_COLORS[c % 4],
                    label=f"θ* = {th} rad")
        ax.axhline(1.0, color="k", lw=0.8)
        ax.set_xticks(x, names, rotation=35, ha="right", fontsize=8)
        ax.set_title(f"H4: {what}", fontsize=9)
        ax.set(xlabel="belief model (θ-gain/expansion)", ylabel="active / passive (below 1: active lower)")
    ax.legend(fontsize=8, **OUTSIDE)
    fig.suptitle("Belief models: H3 (platooning) regret and H4 (furniture) active/passive ratios "
                 "under every θ-gain × policy family", fontsize=11)
    return fig
