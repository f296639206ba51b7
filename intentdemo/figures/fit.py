"""The figure of a learner fit (fit.png): observed vs predicted controls, fitted vs recorded estimates."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from ..inference.learner_fit import FitResult


def plot_fit(fit: FitResult, scenario, path: Path) -> Path:
    """Top rows: every uncertain player's observed controls uʲ_t and the fitted model's
    πʲ_t(x_t; mean(b̂ʲ_t)); bottom row: the fitted belief means (± std for Gaussian beliefs) and,
    when the observations recorded them, the learners' own estimates."""
    sc = scenario
    uncertain = [sc.players[j] for j in range(len(sc.players)) if sc.players[j].uncertain]
    n_u = max(p.m for p in uncertain)
    fig, axes = plt.subplots(len(uncertain) + 1, max(n_u, sc.d), squeeze=False,
                             figsize=(4.5 * max(n_u, sc.d), 2.6 * (len(uncertain) + 1)))
    K = fit.observed.shape[0]
    t = np.arange(K) * sc.dt
    col = 0
    for k, p in enumerate(uncertain):
        for c, cname in enumerate(p.control_names):
            ax = axes[k, c]
            ax.plot(t, fit.observed[:, col], ".", color="0.35", ms=4, label="observed")
            ax.plot(t, fit.predicted[:, col], color="#ff910a", label="fitted model")
            ax.set(title=f"{p.name}: {cname}", xlabel="time [s]")
            col += 1
        for c in range(p.m, axes.shape[1]):
            axes[k, c].axis("off")
    axes[0, 0].legend(fontsize=7)
    tb = np.arange(K + 1) * sc.dt
    for a in range(axes.shape[1]):
        ax = axes[-1, a]
        if a >= sc.d:
            ax.axis("off")
            continue
        for k, p in enumerate(uncertain):
            mean = fit.means[:, k, a]
            line, = ax.plot(tb, mean, label=f"{p.name} (fitted)")
            if fit.covs is not None:
                std = np.sqrt(np.maximum(fit.covs[:, k, a, a], 0))
                ax.fill_between(tb, mean - std, mean + std, color=line.get_color(), alpha=0.2)
            rec = fit.observations.estimates
            if rec is not None:
                n = min(len(rec), K + 1)
                ax.plot(tb[:n], rec[:n, k, a], "--", color=line.get_color(), label=f"{p.name} (recorded)")
        ax.set(title=f"estimate of {sc.theta_names[a]}", xlabel="time [s]")
        ax.legend(fontsize=7)
    fig.suptitle(f"learner fit: log-likelihood {fit.log_likelihood:.4g}, "
                 + ", ".join(f"{k} = {v['value']:.4g}" + ("" if v["std"] is None else f" ± {v['std']:.2g}")
                             for k, v in list(fit.parameters.items())[:4]), fontsize=9)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
