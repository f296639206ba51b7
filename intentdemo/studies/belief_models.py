"""Robustness of the paper's conclusions to the belief model (reproduce's "belief models" check).

The paper's learners use the first-order family −P_θ expanded at θ* (``solver.game.theta_gain: lq``,
``expansion: truth``). This check re-runs H3 and H4 under every belief model
{lq, implicit} × {truth, prior, grid} from two shipped sweep configs,
``belief_models_h3_platooning.yaml`` (the H3 regret sweep, every θ* × 10 starts) and
``belief_models_h4_furniture.yaml`` (θ* = 0.3, 1.1), and states per model whether

* H3 holds — player 1's mean regret under active is below passive at every θ*;
* H4 holds — the human's task cost and Σ(ψ − θ*)² are lower under active at both θ*;
* the paper's H4 belief observation appears — Σ(μ − θ*)² higher under active at 0.3, lower at 1.1.

Its values keep what belief_models.png is drawn from (``H3 regret``: per belief model θ*, mean
and std of player 1's regret and n; ``H4 measures``: per belief model and θ*, the human's task
cost, Σ(ψ − θ*)² and Σ(μ − θ*)² of active and passive), so ``intentdemo plot`` re-draws it.

docs/belief_models.md has the tables of a full run.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..experiment.config import ExperimentConfig, from_dict
from ..experiment.pipeline import run_experiment
from ..figures.reproduce import draw
from .claims import (BY_CONSTRUCTION_RHO2_0, H3_STATEMENT, H4_STATEMENT, Claim,
                     exclusion, exclusion_note, furniture_measures, mean_std, shipped_config,
                     sweep_rows)
from .sweep import plan

THETA_GAINS, EXPANSIONS = ("lq", "implicit"), ("truth", "prior", "grid")
H3_CONFIG, H4_CONFIG = "belief_models_h3_platooning.yaml", "belief_models_h4_furniture.yaml"
TG, EX = "solver.game.theta_gain", "solver.game.expansion"


def h3_table(out: Path, quick: bool) -> tuple[dict, dict]:
    """({(θ-gain, expansion): {theta, active/passive mean and std of player 1's regret, n,
    game_time_s}}, the invalid points left out (:func:`.claims.exclusion`)) from the H3 sweep
    (quick: θ* ∈ {0.1, 0.9}, one start)."""
    grid = {"parameters.theta": [0.1, 0.9], "parameters.start_seed": [0]} if quick else None
    rows, _, excluded = sweep_rows(H3_CONFIG, out, grid)
    table = {}
    for tg in THETA_GAINS:
        for ex in EXPANSIONS:
            mine = [r for r in rows if r[TG] == tg and r[EX] == ex]
            stats = {m: mean_std(mine, "parameters.theta", "regret.human", m) for m in ("active", "passive")}
            entry = {"theta": stats["active"]["x"], "n": stats["active"]["n"]}
            for model, s in stats.items():
                entry[model], entry[f"{model}_std"] = s["mean"], s["std"]
            entry["game_time_s"] = float(np.mean([r["solve_time_s"] for r in mine if r["model"] == "passive"]))
            entry["holds"] = all(a < p for a, p in zip(entry["active"], entry["passive"]))
            table[tg, ex] = entry
    return table, exclusion(excluded, rows)


def h4_table() -> dict:
    """{(θ-gain, expansion): {θ*: human's cost, Σ(ψ − θ*)², Σ(μ − θ*)² per model}, verdicts}."""
    cfg = shipped_config(H4_CONFIG)
    table: dict = {}
    for point in plan(cfg, H4_CONFIG):
        run_cfg = from_dict(ExperimentConfig, point.config, point.where)
        res = run_experiment(run_cfg, point.where)
        entry = table.setdefault((point.values[TG], point.values[EX]), {})
        entry[float(res.scenario.theta_true[0])] = {m: v for m, v in furniture_measures(res).items()
                                                    if m != "complete"}
        entry.setdefault("game_time_s", []).append(res.timing["game_solve_s"])
    for entry in table.values():
        a, p = ({th: v[m] for th, v in entry.items() if th != "game_time_s"} for m in ("active", "passive"))
        entry["holds"] = all(a[th]["cost"] < p[th]["cost"] and a[th]["angle"] < p[th]["angle"] for th in a)
        entry["belief_observation"] = (a[0.3]["belief"] > p[0.3]["belief"]
                                       and a[1.1]["belief"] < p[1.1]["belief"])
        entry["game_time_s"] = float(np.mean(entry["game_time_s"]))
    return table


def check_belief_models(out: Path, quick: bool) -> Claim:
    (h3, left_out), h4 = h3_table(out, quick), h4_table()
    name = lambda key: f"{key[0]}/{key[1]}"  # noqa: E731
    holds = all(e["holds"] for e in h3.values()) and all(e["holds"] for e in h4.values())
    values = {"H3 holds": {name(k): e["holds"] for k, e in h3.items()},
              "H4 holds": {name(k): e["holds"] for k, e in h4.items()},
              "H4-belief appears": {name(k): e["belief_observation"] for k, e in h4.items()},
              "H3 mean regret active − passive": {name(k): float(np.mean(np.subtract(e["active"], e["passive"])))
                                                  for k, e in h3.items()},
              "game + family solve s (H3, H4)": {name(k): [h3[k]["game_time_s"], h4[k]["game_time_s"]]
                                                 for k in h3},
              "H3 excluded_invalid_points": left_out,
              "H3 regret": {name(k): {f: e[f] for f in ("theta", "active", "active_std", "passive",
                                                         "passive_std", "n")} for k, e in h3.items()},
              "H4 measures": {name(k): {f"{th:g}": v for th, v in e.items() if isinstance(th, float)}
                              for k, e in h4.items()}}
    figure = draw("belief_models", out, {"BM": values})
    n = max(next(iter(h3.values()))["n"])
    return Claim("BM", "Robustness to the belief model: H3 (player 1's mean regret active < passive at "
                 "every θ*) and H4 (human's task cost and Σ(ψ − θ*)² active < passive at θ* = 0.3 and "
                 "1.1) hold under every θ-gain {lq, implicit} × family expansion {truth, prior, grid}.",
                 f"the H3 and H4 verdicts per belief model (H3: {len(next(iter(h3.values()))['theta'])} θ* × "
                 f"{n} starts); the H4 belief observation; mean solve times",
                 values, holds, figure, paper_statement=f"{H3_STATEMENT}; {H4_STATEMENT}",
                 by_construction=True,
                 by_construction_reason=BY_CONSTRUCTION_RHO2_0 + "; under every belief model, since the "
                 "demonstration problem plans against the same policy family the simulated learners use",
                 notes=[f"{name(k)}: H3 mean regret active " + ", ".join(
                     f"{a:.3g}±{sa:.2g}" for a, sa in zip(e["active"], e["active_std"])) + "; passive "
                     + ", ".join(f"{p:.3g}±{sp:.2g}" for p, sp in zip(e["passive"], e["passive_std"]))
                     + f" (θ* = {', '.join(f'{t:.3g}' for t in e['theta'])})" for k, e in h3.items()]
                 + [exclusion_note(Path(H3_CONFIG).stem, left_out)])
