"""Aggregate plots of a sweep, grouped by the first grid key (mean ± std over the other keys).

* ``sweep_estimate_error.png`` — |θ̂_t − θ*_t| against t for every value of the group key,
  active (solid) and passive (dashed), one panel per uncertain player;
* ``sweep_metrics.png`` — regret (or total cost, without a complete run) of every player,
  steps to reach θ* and path deviation from passive, against the group key, per model.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import NullFormatter

from .config import SweepConfig
from .plots import COLORS
from .sweep import _cell, columns, group_key

STYLE = {"active": "-", "passive": "--", "complete": ":"}


def _group_values(values: list) -> tuple[list, dict, bool]:
    """Distinct group values in order, their x positions (the values if numeric, else 0, 1, …)
    and whether they are numeric."""
    distinct = list(dict.fromkeys(values))
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in distinct)
    return distinct, {v: (float(v) if numeric else float(k)) for k, v in enumerate(distinct)}, numeric


def plot_estimate_error(series, sweep: SweepConfig, path: Path) -> Path | None:
    key = group_key(sweep)
    players = list(dict.fromkeys(s[2] for s in series))
    if not players:
        return None
    groups = list(dict.fromkeys(_cell(s[0].get(key)) if key else "" for s in series))
    cmap = plt.get_cmap("viridis", max(2, len(groups)))
    fig, axes = plt.subplots(1, len(players), figsize=(6 * len(players), 3.6), squeeze=False)
    for a, player in enumerate(players):
        ax = axes[0, a]
        for g_idx, g in enumerate(groups):
            for model in ("active", "passive"):
                errs = [s[4] for s in series if s[1] == model and s[2] == player
                        and (_cell(s[0].get(key)) if key else "") == g]
                if not errs:
                    continue
                t = next(s[3] for s in series if s[1] == model and s[2] == player)
                E = np.vstack(errs)
                mean, std = E.mean(axis=0), E.std(axis=0)
                label = f"{model}" + (f", {key}={g}" if key else "")
                ax.plot(t, mean, STYLE[model], color=cmap(g_idx), label=label)
                if len(errs) > 1:
                    ax.fill_between(t, mean - std, mean + std, color=cmap(g_idx), alpha=0.15)
        ax.set_title(f"{player}: estimate error |θ̂ − θ*| (mean ± std)")
        ax.set_xlabel("time [s]")
        ax.legend(fontsize=7, ncol=2)
    return _save(fig, path)


def plot_metrics(rows: list[dict], sweep: SweepConfig, path: Path) -> Path | None:
    key = group_key(sweep)
    ok = [r for r in rows if r["status"] == "ok"]
    if not ok:
        return None
    cols = columns(ok)
    prefix = "regret." if any(c.startswith("regret.") for c in cols) else "cost."
    panels = [c for c in cols if c.startswith(prefix)] + \
        [c for c in cols if c.startswith("steps_to_reach.")] + \
        (["path_deviation"] if "path_deviation" in cols else [])
    distinct, xpos, numeric = _group_values([r.get(key, "") if key else "" for r in ok])
    log = numeric and len(distinct) > 2 and min(distinct) > 0 and max(distinct) / min(distinct) > 10
    ncols = min(4, len(panels))
    nrows = -(-len(panels) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.2 * ncols, 3.4 * nrows), squeeze=False)
    for ax in axes.flat[len(panels):]:
        ax.axis("off")
    for ax, col in zip(axes.flat, panels):
        for model in dict.fromkeys(r["model"] for r in ok):
            xs, means, stds = [], [], []
            for g in distinct:
                v = np.array([r[col] for r in ok if r["model"] == model and (r.get(key, "") if key else "") == g
                              and r.get(col) is not None], float)
                if v.size:
                    xs.append(xpos[g]), means.append(v.mean()), stds.append(v.std())
            if not xs:
                continue
            xs, means, stds = map(np.asarray, (xs, means, stds))
            ax.errorbar(xs, means, yerr=stds, fmt="o" + STYLE.get(model, "-"), capsize=3,
                        color=COLORS.get(model), label=model)
            ax.fill_between(xs, means - stds, means + stds, color=COLORS.get(model), alpha=0.2)
        ax.set_title(col, fontsize=9)
        ax.set_xlabel(key or "")
        if log:
            ax.set_xscale("log")
            ax.xaxis.set_minor_formatter(NullFormatter())
        if log or not numeric:
            ax.set_xticks([xpos[g] for g in distinct], [str(g) for g in distinct],
                          rotation=0 if numeric else 30)
        ax.legend(fontsize=7)
    return _save(fig, path)


def plot_sweep(rows: list[dict], series, sweep: SweepConfig, out: Path) -> list[Path]:
    paths = [plot_estimate_error(series, sweep, out / "sweep_estimate_error.png"),
             plot_metrics(rows, sweep, out / "sweep_metrics.png")]
    return [p for p in paths if p is not None]


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
