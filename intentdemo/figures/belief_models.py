"""The figure of reproduce's belief-model check (belief_models_h3.png): H3 under every belief model."""

from __future__ import annotations

from pathlib import Path

from .canvas import pyplot, save
from .style import line_kw


def plot_belief_models_h3(h3: dict, path: Path) -> Path:
    """Player 1's regret (mean ± std per θ*) under active and passive in one panel per belief
    model: ``h3`` maps (θ-gain, expansion) to {theta, active, active_std, passive, passive_std}
    (:func:`intentdemo.studies.belief_models.h3_table`); rows are θ-gains, columns expansions."""
    gains = list(dict.fromkeys(tg for tg, _ in h3))
    expansions = list(dict.fromkeys(ex for _, ex in h3))
    fig, axes = pyplot().subplots(len(gains), len(expansions), figsize=(11, 5.5), sharex=True,
                                  sharey=True, squeeze=False)
    for (tg, ex), e in h3.items():
        ax = axes[gains.index(tg), expansions.index(ex)]
        for model in ("active", "passive"):
            ax.errorbar(e["theta"], e[model], e[f"{model}_std"], marker="o", capsize=2,
                        **line_kw(model))
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_title(f"theta_gain {tg}, expansion {ex}", fontsize=9)
    for ax in axes[-1]:
        ax.set_xlabel("θ*: target lane (lateral position) [m]")
    axes[0, 0].set_ylabel("player 1's regret")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("H3 (platooning): player 1's regret against θ* under each belief model", fontsize=11)
    return save(fig, path)
