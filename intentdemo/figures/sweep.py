"""Aggregate figures of a sweep, grouped by the first grid key (mean ± std over the other keys).

* ``sweep_estimate_error`` — ‖θ̂_t − θ*_t‖ against t for every value of the group key, one line
  style per model, one panel per uncertain player;
* ``sweep_metrics`` — regret (or total cost, without a complete run) of every player, steps to
  reach θ* and path deviation from passive, against the group key, one colour per model.

Titles and axes are in words with units (from the points' recorded symbols). Where a metric is
undefined for some points of a group (θ* never reached), the point is annotated "k/n" (k of the
n points have a value, the mean is over those k), and a group where none has one is drawn as an
open marker on the x axis labelled "0/n", so a curve never silently ends.

The figures draw the rows and series of :func:`intentdemo.io.sweep_table.collect` (a sweep's
``sweep`` block: its group key and path states); :func:`intentdemo.studies.sweep.replot_sweep`
re-draws a folder.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from ..io.sweep_table import RATIO, value_labels
from ..model.interaction import informed
from ..model.scenario import Quantity
from .canvas import legend_line, null_formatter, pyplot, save
from .style import model_style

#: the figures of a sweep, by file name
SWEEP_FIGURES = ("sweep_estimate_error", "sweep_metrics")


def recorded_symbols(out: Path) -> dict:
    """The recorded units and labels (scenario.symbols) of the first successful point."""
    for path in sorted((Path(out) / "points").glob("*.json")):
        if not path.name.endswith(".error.json"):
            return json.loads(path.read_text())["scenario"].get("symbols") or {}
    return {}


def _unit(quantities: list[Quantity]) -> str:
    """The common unit of ``quantities`` ('' when none or mixed)."""
    units = {q.unit for q in quantities}
    return units.pop() if len(units) == 1 else ""


def key_label(key: str | None, symbols: dict) -> str:
    """A swept dotted key in words, with its unit where the scenario declares one."""
    if not key:
        return ""
    if key == RATIO:
        return "weight ratio ρ2/ρ1"
    if key in ("rho1", "rho2"):
        return {"rho1": "ρ1 (weight of the task cost)", "rho2": "ρ2 (weight of the teaching term)"}[key]
    if key == "parameters.theta":
        intents = [Quantity.from_dict(q) for q in symbols.get("intent", [])]
        if len(intents) == 1:
            return f"θ*: {intents[0].axis_label}"
        return "θ*" + (f" [{_unit(intents)}]" if _unit(intents) else "")
    entry = re.fullmatch(r"parameters\.theta\[(\d+)\]", key)
    intents = [Quantity.from_dict(q) for q in symbols.get("intent", [])]
    if entry and int(entry.group(1)) < len(intents):          # one component of θ*
        return f"θ*: {intents[int(entry.group(1))].axis_label}"
    if key.startswith("parameters."):
        return f"scenario parameter '{key.removeprefix('parameters.')}'"
    if key.startswith("noise.sigma."):
        return f"actuation noise σ of {key.removeprefix('noise.sigma.')}"
    return key.replace(".", " ").replace("_", " ")


def player_label(name: str, symbols: dict) -> str:
    """A player as figures name it: its number and name, "player 1 'left'" (the order of the
    recorded symbols; the name alone without them)."""
    players = list(symbols.get("controls", {}))
    return f"player {players.index(name) + 1} '{name}'" if name in players else f"'{name}'"


def metric_label(col: str, symbols: dict, path_states: list[str]) -> tuple[str, str]:
    """(title, y-axis label) of a sweep.csv metric column."""
    kind, _, rest = col.partition(".")
    name, _, switch = rest.partition("@t")
    player = player_label(name, symbols)
    after = f" after the θ* switch at step {switch}" if switch else ""
    if kind == "regret":
        return f"regret of {player} (total cost − complete information)", "regret"
    if kind == "cost":
        return f"total cost of {player}", "total cost"
    if kind == "steps_to_reach":
        who, _, component = name.partition(".")     # <player>.<θ component> (d ≥ 2)
        intents = {q.name: q for q in (Quantity.from_dict(q) for q in symbols.get("intent", []))}
        of = f" of the {intents[component].text}" if component in intents else \
            (f" of {component}" if component else "")
        return (f"steps until the estimate{of} of {player_label(who, symbols)} reaches θ*{after}",
                "steps")
    if col == "path_deviation":
        states = [Quantity.from_dict(q) for q in symbols.get("state", [])]
        chosen = [q for q in states if q.name in path_states] or states
        unit = _unit(chosen)
        return ("largest distance of the path from passive",
                "path deviation" + (f" [{unit}]" if unit else ""))
    return col, col


def _group_values(values: list) -> tuple[list, dict, bool]:
    """Distinct group values in order, their x positions (the values if numeric, else 0, 1, …)
    and whether they are numeric."""
    distinct = list(dict.fromkeys(values))
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in distinct)
    return distinct, {v: (float(v) if numeric else float(k)) for k, v in enumerate(distinct)}, numeric


def figure_estimate_error(series, sweep, symbols: dict):
    key = sweep.group_key
    series = [s for s in series if not informed(s[1])]   # an informed model's estimate is θ*
    players = list(dict.fromkeys(s[2] for s in series))
    if not players:
        return None
    groups = list(dict.fromkeys(s[0].get(key) if key else "" for s in series))
    cmap = pyplot().get_cmap("viridis", max(2, len(groups)))
    intents = [Quantity.from_dict(q) for q in symbols.get("intent", [])]
    unit = _unit(intents)
    labels = value_labels(groups)
    fig, axes = pyplot().subplots(1, len(players), figsize=(6.5 * len(players), 4.0), squeeze=False)
    for a, player in enumerate(players):
        ax = axes[0, a]
        models = list(dict.fromkeys(s[1] for s in series))
        counts, handles, invariant = set(), [], []
        for model in models:
            color, ls, name = model_style(model)
            curves = {}
            for g in groups:
                errs = [s[4] for s in series if s[1] == model and s[2] == player
                        and (s[0].get(key) if key else "") == g]
                if errs:
                    counts.add(len(errs))
                    E = np.vstack(errs)
                    curves[g] = (E.mean(axis=0), E.std(axis=0), len(errs))
            t = next(s[3] for s in series if s[1] == model and s[2] == player)
            same = len(curves) > 1 and all(np.allclose(c[0], next(iter(curves.values()))[0], rtol=1e-9,
                                                       atol=1e-12) for c in curves.values())
            if same or not key:                 # the model does not depend on the group: one curve
                mean, std, n = next(iter(curves.values()))
                ax.plot(t, mean, ls=ls, color=color, lw=1.8)
                if n > 1:
                    ax.fill_between(t, mean - std, mean + std, color=color, alpha=0.12, lw=0)
                handles.append(legend_line(color=color, ls=ls, lw=1.8, label=name))
                invariant += [name] if same else []
                continue
            for g_idx, g in enumerate(groups):
                if g in curves:
                    mean, std, n = curves[g]
                    ax.plot(t, mean, ls=ls, color=cmap(g_idx))
                    if n > 1:
                        ax.fill_between(t, mean - std, mean + std, color=cmap(g_idx), alpha=0.12, lw=0)
            handles.append(legend_line(color="0.3", ls=ls, label=name))
        if key:
            handles += [legend_line(color=cmap(k), lw=3, label=f"{key_label(key, symbols)} = {labels[g]}")
                        for k, g in enumerate(groups)]
        ax.legend(handles=handles, fontsize=7, ncol=2)
        same = f"\n{', '.join(invariant)}: the same at every {key_label(key, symbols)} (one curve, its own colour)" \
            if invariant else ""
        ax.set(title=f"estimate error of {player_label(player, symbols)} ({spread_text(counts, 'line')}){same}",
               xlabel="time [s]", ylabel="‖θ̂ − θ*‖" + (f" [{unit}]" if unit else ""))
    return fig


def spread_text(counts: set[int], per: str, band: str = "band") -> str:
    """What a line or group shows: 'one run per line' (no spread), else 'mean ± 1 std (band) over
    n points per line' (n = '2' or '2/3' where groups differ)."""
    if counts <= {1}:
        return f"one run per {per}, no spread to show"
    n = "/".join(map(str, sorted(counts)))
    return f"mean ± 1 std ({band}) over {n} points per {per}"


def _mark_none(ax, x, text: str, color) -> None:
    """An open marker at the top of the panel: no point of the group has the metric."""
    ax.plot([x], [0.97], marker="o", mfc="none", mec=color, mew=1.5, ms=10, ls="",
            transform=ax.get_xaxis_transform(), clip_on=False)
    ax.annotate(text, (x, 0.97), xycoords=ax.get_xaxis_transform(), xytext=(0, -16),
                textcoords="offset points", ha="center", fontsize=8, color=color, weight="bold")


def metric_panel(ax, ok: list[dict], col: str, key: str | None, symbols: dict,
                 path_states: list[str], models=None) -> bool:
    """Column ``col`` of the finished rows ``ok`` against the group key, mean ± std per group and
    model (``models``: all in the rows), "k/n" where only k of a group's n points have a value;
    returns whether some group is incomplete."""
    distinct, xpos, numeric = _group_values([r.get(key, "") if key else "" for r in ok])
    log = numeric and len(distinct) > 2 and min(distinct) > 0 and max(distinct) / min(distinct) > 10
    reach, incomplete = col.startswith("steps_to_reach."), False
    for model in models or dict.fromkeys(r["model"] for r in ok):
        color, ls, label = model_style(model)
        xs, means, stds = [], [], []
        for g in distinct:
            group = [r for r in ok if r["model"] == model and (r.get(key, "") if key else "") == g]
            v = np.array([r[col] for r in group if r.get(col) is not None], float)
            if v.size < len(group):
                incomplete = True
                text = f"{v.size}/{len(group)}" + (" reached" if reach else "")
                if v.size:
                    ax.annotate(text, (xpos[g], v.mean()), xytext=(5, 5), weight="bold",
                                textcoords="offset points", fontsize=8, color=color)
                else:
                    _mark_none(ax, xpos[g], text, color)
            if v.size:
                xs.append(xpos[g]), means.append(v.mean()), stds.append(v.std())
        if not xs:
            continue
        xs, means, stds = map(np.asarray, (xs, means, stds))
        ax.errorbar(xs, means, yerr=stds if np.any(stds > 0) else None, fmt="o", ls=ls, capsize=3,
                    color=color, label=label)         # the bars: ±1 std (counts_text says so)
    title, ylabel = metric_label(col, symbols, path_states)
    ax.set_title(title, fontsize=9)
    ax.set(xlabel=key_label(key, symbols), ylabel=ylabel)
    if log:
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(null_formatter())
    if log or not numeric:
        labels = value_labels(distinct)
        ax.set_xticks([xpos[g] for g in distinct], [labels[g] for g in distinct],
                      rotation=0 if numeric else 30)
    if ax.get_legend_handles_labels()[0]:          # no model has a value: only the k/n marks
        ax.legend(fontsize=7)
    return incomplete


def counts_text(ok: list[dict], key: str | None, incomplete: bool) -> str:
    """'mean ± 1 std (error bars) over n points per group', or 'one run per group' (and what
    k/n means, where some are missing)."""
    n = {len([r for r in ok if r["model"] == m and (r.get(key, "") if key else "") == g])
         for m in dict.fromkeys(r["model"] for r in ok)
         for g in dict.fromkeys(r.get(key, "") if key else "" for r in ok)}
    return (spread_text(n - {0}, "group", "error bars")
            + ("; k/n reached: only k of the n points reached θ*, the mean is over those k; "
               "open circle at the top: none reached" if incomplete else ""))


def figure_metrics(rows: list[dict], sweep, symbols: dict):
    key = sweep.group_key
    ok = [r for r in rows if r["status"] == "ok" and r["model"]]    # (model "": no closed loops)
    if not ok:
        return None
    cols = list(dict.fromkeys(c for r in ok for c in r))
    prefix = "regret." if any(c.startswith("regret.") for c in cols) else "cost."
    panels = [c for c in cols if c.startswith(prefix)] + \
        [c for c in cols if c.startswith("steps_to_reach.")] + \
        (["path_deviation"] if "path_deviation" in cols else [])
    ncols = min(3, len(panels)) if len(panels) != 4 else 2     # no empty panel in a 2 × 3 grid
    nrows = -(-len(panels) // ncols)
    fig, axes = pyplot().subplots(nrows, ncols, figsize=(5.0 * ncols, 3.8 * nrows), squeeze=False)
    for ax in axes.flat[len(panels):]:
        ax.remove()
    incomplete = False
    for ax, col in zip(axes.flat, panels):
        incomplete |= metric_panel(ax, ok, col, key, symbols, sweep.path_states)
    fig.suptitle(counts_text(ok, key, incomplete), fontsize=9)
    return fig


def sweep_figures(rows: list[dict], series, sweep, symbols: dict, part: int = 0,
                  parts: int = 1) -> dict:
    """The figures with something to show, by name: of all of them (:data:`SWEEP_FIGURES`),
    ``part``, ``part + parts``, … (``parts`` processes drawing one part each make them all at
    once). ``sweep``: the sweep's ``sweep`` block (its ``group_key`` and ``path_states``)."""
    makers = {"sweep_estimate_error": lambda: figure_estimate_error(series, sweep, symbols),
              "sweep_metrics": lambda: figure_metrics(rows, sweep, symbols)}
    figures = {name: makers[name]() for name in SWEEP_FIGURES[part::parts]}
    return {name: fig for name, fig in figures.items() if fig is not None}


def plot_sweep(rows: list[dict], series, sweep, out: Path, fmt: str = "png",
               part: int = 0, parts: int = 1) -> list[Path]:
    """Write the sweep's figures (those of ``part`` of ``parts``) into ``out`` as ``<name>.<fmt>``."""
    figures = sweep_figures(rows, series, sweep, recorded_symbols(out), part, parts)
    return [save(fig, Path(out) / f"{name}.{fmt}") for name, fig in figures.items()]
