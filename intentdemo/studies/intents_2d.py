"""The paper's questions with an intent of two dimensions (reproduce's check "D2", issue 24).

The navigation game (``scenarios/navigation.py``): the person's goal θ = (g_x, g_y) is
uncertain to the robot. Two shipped sweeps:

* ``d2_navigation_expansions.yaml`` — θ* = (4, 2) switching in g_y only (to 0.5 at t = 12), the
  teaching law computed once; the robot's Gaussian belief (full 2 × 2 covariance) and its
  gradient-MLE point estimate, each with the learners' family at θ* (``truth``: it leaks θ*), at
  the prior mean (``prior``) and on the grid (``grid``, no leak);
* ``d2_navigation_goal_sweep.yaml`` — a constant θ* with g_y swept (g_x = 4), Gaussian, grid.

and four verdicts computed from their numbers:

* **D2** — does active demonstration still reach θ* faster than passive, per component: in every
  segment of the schedule and for every component whose θ*_a jumps there by more than ``LARGE``
  (at t = 0 from the robot's prior mean: both; at the switch: g_y), active reaches it (|θ̂_a − θ*_a| ≤ fraction × its start) in fewer
  steps than passive, or passive never does;
* **D2-cross** — does teaching one component cost information in the other: after the switch of
  g_y, the largest error of g_x (the component that did not change) under active against passive,
  and the Gaussian belief's final σ of g_x;
* **D2-leak** — how far the ``truth`` family's leak moves the verdicts: D2 and D2-cross per
  expansion (truth vs prior vs grid);
* **D2-sweep** — over g_y: active's cumulative squared error below passive per component.

``--quick`` runs the Gaussian belief only and three of the five g_y.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..experiment.pipeline import build_scenario
from ..figures.reproduce import draw
from ..games.family import prior_mean
from .claims import Claim, exclusion, exclusion_note, shipped_config, sweep_rows

EXPANSIONS_CONFIG, GOAL_CONFIG = "d2_navigation_expansions.yaml", "d2_navigation_goal_sweep.yaml"
EX, EST, GOAL = "solver.game.expansion", "parameters.estimator", "parameters.theta[1]"
PLAYER = "robot"
#: a component whose error at a segment's start is below this (m) has nothing to learn there
LARGE = 0.1


def _at(start: int) -> str:
    return f"@t{start}" if start else ""


def _reach(row: dict, q: str, start: int) -> float:
    """Steps until component q reaches θ*_q in the segment starting at ``start`` (∞: never)."""
    v = row.get(f"steps_to_reach.{PLAYER}.{q}{_at(start)}")
    return np.inf if v is None else float(v)


def _segments(cfg) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """(start, θ* before, θ* from it on) of every schedule segment (before t = 0: the robot's
    prior mean)."""
    scenario = build_scenario(cfg, EXPANSIONS_CONFIG)
    out, before = [], prior_mean(scenario, scenario.player_index(PLAYER))
    for e in cfg.theta_schedule:
        out.append((e.t, before, np.asarray(e.theta, float)))
        before = np.asarray(e.theta, float)
    return out


def switch_table(out: Path, quick: bool) -> tuple[dict, dict, list[str]]:
    """({(estimator, expansion): per-component steps to reach, the unchanged component's largest
    error after the switch and final σ, per model}, the points left out, the component names)."""
    grid = {EST: ["gaussian"]} if quick else None
    rows, _, excluded = sweep_rows(EXPANSIONS_CONFIG, out, grid)
    cfg = shipped_config(EXPANSIONS_CONFIG)
    names = ["gx", "gy"]
    segments = _segments(cfg)
    switch = segments[-1][0]
    table = {}
    for est in dict.fromkeys(r[EST] for r in rows):
        for ex in cfg.sweep.grid[EX]:
            mine = {r["model"]: r for r in rows if r[EST] == est and r[EX] == ex}
            if not mine:
                continue
            entry = {}
            for model in ("active", "passive"):
                r = mine[model]
                entry[model] = {
                    "steps": {q: [_reach(r, q, t) for t, *_ in segments] for q in names},
                    "end_error": {q: [r[f"end_error.{PLAYER}.{q}{_at(t)}"] for t, *_ in segments] for q in names},
                    "cumulative_squared_error": {q: r[f"cumulative_squared_error.{PLAYER}.{q}"] for q in names},
                    "unchanged_max_error_after_switch": r[f"max_error.{PLAYER}.gx@t{switch}"],
                    "final_std": {q: r.get(f"final_std.{PLAYER}.{q}") for q in names}}
            # D2: per segment and component that jumps, active reaches θ*_a first, or both reach
            # it at the same step (or never) and active ends the segment closer
            faster = []
            for k, (t, before, after) in enumerate(segments):
                for a, q in enumerate(names):
                    if abs(after[a] - before[a]) > LARGE:
                        act, pas = ((entry[m]["steps"][q][k], entry[m]["end_error"][q][k])
                                    for m in ("active", "passive"))
                        faster.append(bool(act < pas))
            entry["faster"] = all(faster)
            entry["cross_cost"] = bool(entry["active"]["unchanged_max_error_after_switch"]
                                       > entry["passive"]["unchanged_max_error_after_switch"])
            table[est, ex] = entry
    return table, exclusion(excluded, rows), names


def goal_table(out: Path, quick: bool) -> tuple[dict, dict]:
    """{g_y: {component: (active, passive) cumulative squared error}} of the goal sweep."""
    cfg = shipped_config(GOAL_CONFIG)
    values = cfg.sweep.grid[GOAL]
    grid = {GOAL: values[::2]} if quick else None
    rows, _, excluded = sweep_rows(GOAL_CONFIG, out, grid)
    table = {}
    for gy in sorted({r[GOAL] for r in rows}):
        by = {r["model"]: r for r in rows if r[GOAL] == gy}
        table[gy] = {q: [by[m][f"cumulative_squared_error.{PLAYER}.{q}"] for m in ("active", "passive")]
                     for q in ("gx", "gy")}
    return table, exclusion(excluded, rows)


def _inf(v):
    return None if v == np.inf else v


def check_intents_2d(out: Path, quick: bool) -> list[Claim]:
    switch, left_out, names = switch_table(out, quick)
    goals, goals_left_out = goal_table(out, quick)
    name = lambda key: f"{key[0]}/{key[1]}"  # noqa: E731
    figure = draw("d2_navigation", out)
    statement = ("Sec. VI-A, H1 and H2, asked of a two-dimensional intent (the person's goal "
                 "(g_x, g_y), θ* switching in g_y only; issue 24): “Uncertain agents coordinating "
                 "under Algorithm 1 reduce uncertainty faster than passive game-theoretic models "
                 "that do not account for agent learning.”; “The pre-computed intent demonstration "
                 "feedback policy π̄¹_t can efficiently convey the certain player's unforeseen "
                 "changes in its intent without the need of recomputing π̄¹_t.”")
    steps = {name(k): {m: {q: [_inf(s) for s in e[m]["steps"][q]] for q in names} for m in ("active", "passive")}
             for k, e in switch.items()}
    d2 = Claim("D2", "Active demonstration reaches θ* faster than passive per component: in both "
               "segments (t < 12 and after g_y switches at t = 12), every component whose θ*_a jumps "
               f"there by more than {LARGE} m (at t = 0 from the prior mean) reaches θ*_a in fewer "
               "steps under active (or as many, or neither does, and active ends the segment "
               "closer to it), under "
               "every belief model (Gaussian / gradient MLE × truth / prior / grid).",
               "steps until |θ̂_a − θ*_a| ≤ fraction × its value at the segment start, per component "
               "and segment (None: never); the error at the segment's end",
               steps | {"end error": {name(k): {m: e[m]["end_error"] for m in ("active", "passive")}
                                      for k, e in switch.items()},
                        "excluded_invalid_points": left_out},
               all(e["faster"] for e in switch.values()), figure, paper_statement=statement,
               notes=[exclusion_note(Path(EXPANSIONS_CONFIG).stem, left_out)])
    cross = {name(k): {m: {"max |θ̂_x − θ*_x| after the switch": e[m]["unchanged_max_error_after_switch"],
                           "final σ": e[m]["final_std"]} for m in ("active", "passive")}
             for k, e in switch.items()}
    d2_cross = Claim("D2-cross", "Teaching the switch of g_y costs no information about g_x: after the "
                     "switch, g_x's largest estimate error under active is not above passive's, "
                     "under every belief model.",
                     "max_t≥12 |θ̂_x − θ*_x| per model, and the Gaussian belief's final σ per component",
                     cross, not any(e["cross_cost"] for e in switch.values()), figure,
                     paper_statement=statement)
    by_expansion = {}
    for (est, ex), e in switch.items():
        by_expansion.setdefault(est, {})[ex] = {"D2": e["faster"], "D2-cross (a cost)": e["cross_cost"]}
    moved = {est: len({tuple(v.values()) for v in per.values()}) > 1 for est, per in by_expansion.items()}
    spread = {f"{est}/{q}": [float(np.ptp([switch[est, ex][m]["cumulative_squared_error"][q]
                                           for ex in per])) for m in ("active", "passive")]
              for est, per in by_expansion.items() for q in names}
    d2_leak = Claim("D2-leak", "The truth family's θ* leak does not move the 2-D verdicts: D2 and "
                    "D2-cross come out the same under truth, prior and grid.",
                    "the verdicts per expansion; the spread (max − min over expansions) of each "
                    "component's cumulative squared error, active and passive",
                    {"verdicts": by_expansion, "spread of Σ(θ̂_a − θ*_a)² [active, passive]": spread},
                    not any(moved.values()), paper_statement=statement)
    sweep_holds = all(a < p for per in goals.values() for a, p in per.values())
    d2_sweep = Claim("D2-sweep", "Over the goal's g_y (constant θ*, g_x = 4), active's cumulative "
                     "squared estimate error is below passive's in each component.",
                     "Σ_t (θ̂_a − θ*_a)² per component [active, passive] at each g_y",
                     {f"g_y = {gy:g}": per for gy, per in goals.items()}
                     | {"excluded_invalid_points": goals_left_out}, sweep_holds, figure,
                     paper_statement=statement,
                     notes=[exclusion_note(Path(GOAL_CONFIG).stem, goals_left_out),
                            "ρ2 > 0 makes active minimise Σ‖θ̂ − θ*‖² (with its task cost): lower "
                            "norm errors are its objective; the per-component split is not"])
    return [d2, d2_cross, d2_leak, d2_sweep]
