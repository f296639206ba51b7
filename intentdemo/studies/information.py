"""Open-loop as well as feedback Nash (reproduce's "information" check, docs/information.md).

The paper's players play, and its learners assume, a feedback Nash equilibrium (FNE). This check
re-runs H1–H4 from the configs of their reproduce checks under every pair (the structure played,
``solver.game.information``; the structure the learners assume, ``learners_information``) of
{feedback, open_loop}², each sweep's grid extended by the two keys:

* H1 — the bimanual ratio sweep: the right arm's steps to reach θ* faster under active than
  passive at every ratio, no slower as the ratio grows, the left arm exaggerating more;
* H2 — the lunar lander's θ* switch: the autopilot reaches θ* sooner under active, after t = 0
  and after the switch;
* H3 — the regret sweeps of platooning and the lunar lander: player 1's mean regret below
  passive at every θ*;
* H4 — furniture at θ* = 0.3 and 1.1: the human's task cost and Σ(ψ − θ*)² lower under active
  (and whether the paper's belief observation appears);

and, per pair, the learners' belief error Σ_t‖θ̂ − θ*‖² (active, passive), and the time of the
game solve (with the learners' family) and of player 1's demonstration solve on each scenario,
measured apart from the sweeps (:func:`solve_times`: maps built first, the pairs interleaved,
medians). A pair is named ``played/assumed`` (``feedback/open_loop``: FNE played, learners
reading it as an OLNE).
"""

from __future__ import annotations

import time
from itertools import product
from pathlib import Path

import numpy as np

from ..experiment.config import compiles, load_config
from ..experiment.demonstration import demonstrate
from ..experiment.pipeline import prepare
from ..figures.reproduce import draw
from ..games.equilibrium import game_problem, solve_game
from ..games.family import learner_families
from ..io.catalog import config_folder
from ..solvers.problem import INFORMATION
from .claims import (BY_CONSTRUCTION_RHO2_0, H3_STATEMENT, H4_STATEMENT, Claim, belief_error,
                     exclusion, exclusion_note, furniture_table, h1_numbers, h1_verdicts,
                     planned_results, regret_table, sweep_rows)

IN, LI = "solver.game.information", "solver.game.learners_information"
PAIRS = tuple(product(INFORMATION, INFORMATION))     #: (played, assumed)
GRID = {IN: list(INFORMATION), LI: list(INFORMATION)}
#: the H3 regret sweeps (environment → config, the grid of a quick run)
H3_REGRET = {"platooning": ("h3_platooning_regret.yaml",
                            {"parameters.theta": [0.9], "parameters.start_seed": [0]}),
             "lunar_lander": ("h3_lunar_lander_regret.yaml", {"parameters.theta": [5.0, 50.0]})}
TIMED = {"bimanual": "h1_bimanual_ratio_sweep.yaml", "lunar_lander": "h2_lunar_lander.yaml",
         "platooning": "h3_platooning.yaml", "furniture": "h4_furniture_theta_1.1.yaml"}
FNE_STATEMENT = ("Sec. III: “Specifically, in our work, we consider feedback Nash equilibrium "
                 "(FNE), wherein each player i ∈ N solves for a policy πⁱ_t(x_t) which gets access "
                 "to the current joint physical state, x_t, at any time, and outputs an action.”")


def label(pair: tuple[str, str]) -> str:
    return f"{pair[0]}/{pair[1]}"


def h1_table(out: Path, quick: bool) -> tuple[dict, dict, str]:
    """{pair: H1's numbers, verdict and belief error} of the bimanual ratio sweep (quick: ratios
    0.5, 8), the invalid points left out and the sweep's folder."""
    grid = {**({"ratio": [0.5, 8.0]} if quick else {}), **GRID}
    rows, folder, excluded = sweep_rows("h1_bimanual_ratio_sweep.yaml", out, grid,
                                        "information_h1_bimanual")
    table = {}
    for pair in PAIRS:
        mine = [r for r in rows if (r[IN], r[LI]) == pair]
        numbers = h1_numbers(mine)
        table[pair] = {**numbers, "holds": all(h1_verdicts(numbers)),
                       "belief_error": {m: belief_error(mine, m) for m in ("active", "passive")}}
    return table, exclusion(excluded, rows), folder.name


def h2_table() -> dict:
    """{pair: the autopilot's steps to reach θ* per schedule segment (active, passive), verdict
    and belief error} of the lunar lander's θ* switch."""
    table = {}
    for pair, res in planned_results("h2_lunar_lander.yaml", (IN, LI), GRID):
        est = {m: res.metrics[m]["estimates"]["autopilot"] for m in ("active", "passive")}
        steps = {m: e["steps_to_reach"] for m, e in est.items()}
        table[pair] = {**steps, "holds": all(a is not None and (p is None or a < p)
                                             for a, p in zip(steps["active"], steps["passive"])),
                       "belief_error": {m: e["cumulative_squared_error"] for m, e in est.items()}}
    return table


def solve_times(repeats: int) -> dict:
    """{scenario: {pair: {game_s, demonstration_s (medians), game_iterations}}} for the base
    config of each hypothesis (:data:`TIMED`): the game at θ* with the learners' family
    (``solve_game`` and ``learner_families``, as ``prepare`` solves them) and player 1's
    demonstration solve, each pair's maps built first (its ``prepare``), then the pairs
    interleaved ``repeats`` times; interpreted (the default of ``intentdemo run``)."""
    out = {}
    for env, name in TIMED.items():
        cases = {}
        for pair in PAIRS:
            cfg = load_config(config_folder() / name, {IN: pair[0], LI: pair[1]})
            setup = prepare(cfg, name)
            demonstrate(setup, cfg, name)
            problem = game_problem(setup.scenario, jit=compiles(cfg),
                                   fast_math=cfg.solver.fast_math)
            cases[pair] = (cfg, setup, problem, {"game_s": [], "demonstration_s": []})
        for _ in range(repeats):
            for cfg, setup, problem, times in cases.values():
                t0 = time.perf_counter()
                solve_game(setup.scenario, theta=setup.schedule[0], options=cfg.solver.game,
                           problem=problem)
                learner_families(setup.scenario, cfg.solver.game, problem, name,
                                 theta=setup.schedule[0])
                t1 = time.perf_counter()
                demonstrate(setup, cfg, name)
                times["game_s"].append(t1 - t0)
                times["demonstration_s"].append(time.perf_counter() - t1)
        out[env] = {label(pair): {k: float(np.median(v)) for k, v in times.items()}
                    | {"game_iterations": setup.game.result.iterations}
                    for pair, (_, setup, _, times) in cases.items()}
    return out


def check_information(out: Path, quick: bool) -> Claim:
    (h1, h1_left_out, h1_folder), h2 = h1_table(out, quick), h2_table()
    timed = solve_times(1 if quick else 9)
    h3, left_out = {}, {"H1": h1_left_out}
    for env, (name, quick_grid) in H3_REGRET.items():
        grid = {**(quick_grid if quick else {}), **GRID}
        h3[env], left_out[f"H3 {env}"] = regret_table(name, out, (IN, LI), PAIRS, grid,
                                                      folder=f"information_{Path(name).stem}")
    h4 = furniture_table("h4_furniture_theta_0.3.yaml", (IN, LI),
                         {"parameters.theta": [0.3, 1.1], **GRID})
    tables = {"H1": h1, "H2": h2, **{f"H3 {env}": t for env, t in h3.items()}, "H4": h4}

    def per_pair(value) -> dict:
        return {label(p): value(p) for p in PAIRS}

    values = {
        "H1 holds": per_pair(lambda p: h1[p]["holds"]),
        "H2 holds": per_pair(lambda p: h2[p]["holds"]),
        "H3 holds": per_pair(lambda p: all(t[p]["holds"] for t in h3.values())),
        "H4 holds": per_pair(lambda p: h4[p]["holds"]),
        "H4-belief appears": per_pair(lambda p: h4[p]["belief_observation"]),
        "H1 steps to θ* per ratio": {"ratio": h1[PAIRS[0]]["ratio"]} | per_pair(
            lambda p: {m: h1[p][m] for m in ("active", "passive")}),
        "H2 steps to θ* after t = 0 and the switch": per_pair(
            lambda p: {m: h2[p][m] for m in ("active", "passive")}),
        "H3 player 1's mean regret per θ*": {
            env: {"theta": t[PAIRS[0]]["theta"]} | per_pair(
                lambda p, t=t: {m: t[p][m] for m in ("active", "passive")})
            for env, t in h3.items()},
        "H4 human's cost, Σ(ψ − θ*)²": per_pair(
            lambda p: {str(th): {m: {k: h4[p][th][m][k] for k in ("cost", "angle")}
                                 for m in ("active", "passive")} for th in (0.3, 1.1)}),
        "belief error Σ‖θ̂ − θ*‖² (active, passive)": per_pair(
            lambda p: {what: [t[p]["belief_error"][m] for m in ("active", "passive")]
                       for what, t in tables.items() if what != "H4"}
            | {f"H4 θ*={th}": [h4[p][th][m]["belief"] for m in ("active", "passive")]
               for th in (0.3, 1.1)}),
        "solve times s (median)": timed,
        "excluded_invalid_points": left_out}
    holds = all(all(v.values()) for k, v in values.items() if k.endswith(" holds"))
    runs = ", ".join(f"{env} {len(t[PAIRS[0]]['theta'])} θ* × {max(t[PAIRS[0]]['n'])} runs"
                     for env, t in h3.items())
    folders = [h1_folder] + [f"information_{Path(name).stem}" for name, _ in H3_REGRET.values()]
    return Claim(
        "IS", "Robustness to the information structure: H1 (the arm's estimate faster under "
        "active at every ratio, no slower as it grows, the motion exaggerated more), H2, H3 and H4 "
        "hold whether the players play a feedback or an open-loop Nash equilibrium and whether the "
        "learners assume the one played or the other (their policy family, θ-gain and likelihood).",
        "the H1–H4 verdicts per pair played/assumed; steps to θ*, player 1's regret, the "
        "learners' belief error Σ‖θ̂ − θ*‖²; the game (with the learners' family) and "
        f"demonstration solve times per scenario (H3: {runs})",
        values, holds, draw("information", out, {"IS": values}),
        paper_statement=f"{FNE_STATEMENT}; {H3_STATEMENT}; {H4_STATEMENT}", by_construction=True,
        by_construction_reason=BY_CONSTRUCTION_RHO2_0 + " (H3, H4, under every pair: the "
        "demonstration problem plans against the family the simulated learners use, whatever is "
        "played); H1 and H2 (ρ2 > 0) are not by construction",
        notes=[exclusion_note(folder, record)
               for folder, record in zip(folders, left_out.values())])
