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

from itertools import product
from pathlib import Path

import numpy as np

from ..figures.reproduce import draw
from .claims import (BY_CONSTRUCTION_RHO2_0, H3_STATEMENT, H4_STATEMENT, Claim, exclusion_note,
                     furniture_table, regret_table)

THETA_GAINS, EXPANSIONS = ("lq", "implicit"), ("truth", "prior", "grid")
H3_CONFIG, H4_CONFIG = "belief_models_h3_platooning.yaml", "belief_models_h4_furniture.yaml"
TG, EX = "solver.game.theta_gain", "solver.game.expansion"


def h3_table(out: Path, quick: bool) -> tuple[dict, dict]:
    """({(θ-gain, expansion): {theta, active/passive mean and std of player 1's regret, n,
    game_time_s, …}}, the invalid points left out (:func:`.claims.exclusion`)) from the H3 sweep
    (quick: θ* ∈ {0.1, 0.9}, one start; :func:`.claims.regret_table`)."""
    grid = {"parameters.theta": [0.1, 0.9], "parameters.start_seed": [0]} if quick else None
    return regret_table(H3_CONFIG, out, (TG, EX), product(THETA_GAINS, EXPANSIONS), grid)


def h4_table() -> dict:
    """{(θ-gain, expansion): {θ*: human's cost, Σ(ψ − θ*)², Σ(μ − θ*)² per model, verdicts}}
    (:func:`.claims.furniture_table`)."""
    return furniture_table(H4_CONFIG, (TG, EX))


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
