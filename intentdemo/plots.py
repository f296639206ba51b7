"""PNG plots of an experiment: estimates vs θ*, the physical trajectory, per-player costs."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from .experiment import ExperimentResult

COLORS = {"active": "#ff910a", "passive": "#828282", "complete": "#1f77b4"}


def plot_estimates(res: ExperimentResult, path: Path) -> Path:
    """Each uncertain player's estimate mean (± std for Gaussian beliefs) against θ*_t."""
    sc = res.scenario
    uncertain = [p.name for p in sc.players if p.uncertain]
    fig, axes = plt.subplots(len(uncertain), sc.d, figsize=(6 * sc.d, 3 * len(uncertain)),
                             squeeze=False)
    for k, name in enumerate(uncertain):
        for a in range(sc.d):
            ax = axes[k, a]
            for model, run in res.runs.items():
                if model == "complete":
                    continue
                mean = run.means[:, k, a]
                ax.plot(run.t, mean, color=COLORS[model], label=f"{model}")
                if run.covs is not None:
                    std = np.sqrt(np.maximum(run.covs[:, k, a, a], 0))
                    ax.fill_between(run.t, mean - std, mean + std, color=COLORS[model], alpha=0.25)
            run = next(iter(res.runs.values()))
            ax.plot(run.t, run.theta_true[:, a], "k--", label="θ*")
            ax.set_title(f"{name}: estimate of {sc.theta_names[a]}")
            ax.set_xlabel("time [s]")
            ax.legend()
    return _save(fig, path)


def plot_trajectory(res: ExperimentResult, path: Path) -> Path:
    """Every physical state component over time, one line per model."""
    sc = res.scenario
    cols = min(4, sc.n)
    rows = int(np.ceil(sc.n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.5 * cols, 2.6 * rows), squeeze=False)
    for k, name in enumerate(sc.state_names):
        ax = axes.flat[k]
        for model, run in res.runs.items():
            ax.plot(run.t, run.x[:, k], color=COLORS[model], label=model)
        ax.set_title(name)
        ax.set_xlabel("time [s]")
    for ax in list(axes.flat)[sc.n:]:
        ax.axis("off")
    axes.flat[0].legend()
    return _save(fig, path)


def plot_costs(res: ExperimentResult, path: Path) -> Path:
    """Stage cost over time (terminal cost at T) for each player and model."""
    sc = res.scenario
    fig, axes = plt.subplots(1, len(sc.players), figsize=(5 * len(sc.players), 3), squeeze=False)
    for i, p in enumerate(sc.players):
        ax = axes[0, i]
        for model, run in res.runs.items():
            ax.plot(run.t[:-1], run.stage_cost[:-1, i], color=COLORS[model],
                    label=f"{model} (total {run.total_cost[i]:.4g})")
        ax.set_title(f"{p.name}: stage cost")
        ax.set_xlabel("time [s]")
        ax.set_yscale("symlog", linthresh=1e-3)
        ax.legend(fontsize=8)
    return _save(fig, path)


def plot_experiment(res: ExperimentResult, out: Path) -> list[Path]:
    return [plot_estimates(res, out / "estimates.png"), plot_trajectory(res, out / "trajectory.png"),
            plot_costs(res, out / "costs.png")]


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
