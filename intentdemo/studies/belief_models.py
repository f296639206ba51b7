"""Robustness of the paper's conclusions to the belief model (reproduce's "belief models" check).

The paper's learners use the first-order family −P_θ expanded at θ* (``solver.game.theta_gain: lq``,
``expansion: truth``). This check re-runs H3 and H4 under every belief model
{lq, implicit} × {truth, prior, grid} from two shipped sweep configs,
``belief_models_h3_platooning.yaml`` (the H3 regret sweep, every θ* × 10 starts) and
``belief_models_h4_furniture.yaml`` (θ* = 0.3, 1.1), and states per model whether

* H3 holds — player 1's mean regret under active is below passive at every θ*;
* H4 holds — the human's task cost and Σ(ψ − θ*)² are lower under active at both θ*;
* the paper's H4 belief observation appears — Σ(μ − θ*)² higher under active at 0.3, lower at 1.1.

docs/belief_models.md has the tables of a full run.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from ..experiment.config import ExperimentConfig, from_dict
from ..experiment.pipeline import run_experiment
from ..figures.run import line_kw, save
from .reproduce import (BY_CONSTRUCTION_RHO2_0, H3_STATEMENT, H4_STATEMENT, Claim, _by, _config, _sweep,
                        exclusion, exclusion_note)
from .sweep import plan

THETA_GAINS, EXPANSIONS = ("lq", "implicit"), ("truth", "prior", "grid")
H3_CONFIG, H4_CONFIG = "belief_models_h3_platooning.yaml", "belief_models_h4_furniture.yaml"
TG, EX = "solver.game.theta_gain", "solver.game.expansion"


def h3_table(out: Path, quick: bool) -> tuple[dict, dict]:
    """({(θ-gain, expansion): {theta, active/passive mean and std of player 1's regret, n,
    game_time_s}}, the invalid points left out (:func:`.reproduce.exclusion`)) from the H3 sweep
    (quick: θ* ∈ {0.1, 0.9}, one start)."""
    grid = {"parameters.theta": [0.1, 0.9], "parameters.start_seed": [0]} if quick else None
    rows, _, excluded = _sweep(H3_CONFIG, out, grid)
    table = {}
    for tg in THETA_GAINS:
        for ex in EXPANSIONS:
            mine = [r for r in rows if r[TG] == tg and r[EX] == ex]
            entry = {}
            for model in ("active", "passive"):
                by = _by(mine, "parameters.theta", model)
                regrets = [[r["regret.human"] for r in rs] for rs in by.values()]
                entry["theta"] = list(by)
                entry[model] = [float(np.mean(v)) for v in regrets]
                entry[f"{model}_std"] = [float(np.std(v)) for v in regrets]
                entry["n"] = [len(v) for v in regrets]
            entry["game_time_s"] = float(np.mean([r["solve_time_s"] for r in mine if r["model"] == "passive"]))
            entry["holds"] = all(a < p for a, p in zip(entry["active"], entry["passive"]))
            table[tg, ex] = entry
    return table, exclusion(excluded, rows)


def h4_table() -> dict:
    """{(θ-gain, expansion): {θ*: human's cost, Σ(ψ − θ*)², Σ(μ − θ*)² per model}, verdicts}."""
    cfg = _config(H4_CONFIG)
    table: dict = {}
    for point in plan(cfg, H4_CONFIG):
        run_cfg = from_dict(ExperimentConfig, point.config, point.where)
        res = run_experiment(run_cfg, point.where)
        target = float(res.scenario.theta_true[0])
        entry = table.setdefault((point.values[TG], point.values[EX]), {})
        entry[target] = {m: {"cost": float(r.total_cost[0]),
                             "angle": float(np.sum((r.x[:, 2] - target) ** 2)),
                             "belief": res.metrics[m]["estimates"]["robot"]["cumulative_squared_error"]}
                         for m, r in res.runs.items() if m != "complete"}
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
    fig, axes = plt.subplots(len(THETA_GAINS), len(EXPANSIONS), figsize=(11, 5.5), sharex=True, sharey=True)
    for (tg, ex), e in h3.items():
        ax = axes[THETA_GAINS.index(tg), EXPANSIONS.index(ex)]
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
    fig_path = save(fig, out / "belief_models_h3.png")
    holds = all(e["holds"] for e in h3.values()) and all(e["holds"] for e in h4.values())
    values = {"H3 holds": {name(k): e["holds"] for k, e in h3.items()},
              "H4 holds": {name(k): e["holds"] for k, e in h4.items()},
              "H4-belief appears": {name(k): e["belief_observation"] for k, e in h4.items()},
              "H3 mean regret active − passive": {name(k): float(np.mean(np.subtract(e["active"], e["passive"])))
                                                  for k, e in h3.items()},
              "game + family solve s (H3, H4)": {name(k): [h3[k]["game_time_s"], h4[k]["game_time_s"]]
                                                 for k in h3},
              "H3 excluded_invalid_points": left_out}
    n = max(next(iter(h3.values()))["n"])
    return Claim("BM", "Robustness to the belief model: H3 (player 1's mean regret active < passive at "
                 "every θ*) and H4 (human's task cost and Σ(ψ − θ*)² active < passive at θ* = 0.3 and "
                 "1.1) hold under every θ-gain {lq, implicit} × family expansion {truth, prior, grid}.",
                 f"the H3 and H4 verdicts per belief model (H3: {len(next(iter(h3.values()))['theta'])} θ* × "
                 f"{n} starts); the H4 belief observation; mean solve times",
                 values, holds, fig_path.name, paper_statement=f"{H3_STATEMENT}; {H4_STATEMENT}",
                 by_construction=True,
                 by_construction_reason=BY_CONSTRUCTION_RHO2_0 + "; under every belief model, since the "
                 "demonstration problem plans against the same policy family the simulated learners use",
                 notes=[f"{name(k)}: H3 mean regret active " + ", ".join(
                     f"{a:.3g}±{sa:.2g}" for a, sa in zip(e["active"], e["active_std"])) + "; passive "
                     + ", ".join(f"{p:.3g}±{sp:.2g}" for p, sp in zip(e["passive"], e["passive_std"]))
                     + f" (θ* = {', '.join(f'{t:.3g}' for t in e['theta'])})" for k, e in h3.items()]
                 + [exclusion_note(Path(H3_CONFIG).stem, left_out)])
