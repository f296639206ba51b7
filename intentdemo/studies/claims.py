"""What every check of ``intentdemo reproduce`` is made of: the :class:`Claim` it returns, the
shipped configs it runs (never a same-named file in the working folder), its sweeps and their
statistics, the record of the sweep points it leaves out, the paper's statements it quotes, and
the measures of H1, H3 and H4 that the robustness checks (belief models, information
structures) take per combination of the settings they vary."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..experiment.config import ExperimentConfig, from_dict, load_config
from ..experiment.pipeline import run_experiment
from ..experiment.result import ExperimentResult
from ..io.catalog import config_folder
from ..io.errors import SolverError
from ..io.sweep_table import read_table, valid_rows
from .sweep import plan, run_sweep

BY_CONSTRUCTION_RHO2_0 = (
    "ρ2 = 0: the passive run's controls u¹ = π¹(x; θ*) are a feasible point of player 1's "
    "demonstration problem at exactly the passive task cost (measured: J_demo(U_passive) in the "
    "values), so 'active ≤ passive' only tests that the demonstration solver descends below that "
    "point (exactly so for an LQ game, whose solve is the global optimum)")
H3_STATEMENT = ("Sec. VI-A, H3 results: “Figure 5 shows each player's regret (y-axis) across all "
                "possible true intents of the certain player θ* (x-axis) in both environments. In both "
                "cases, Algorithm 1 yields lower regret for the certain player (Player 1) compared to "
                "the passive game baseline.” (setup: ρ1 = 1, ρ2 = 0)")
H4_STATEMENT = ("Sec. VI-A, H4 results: “Even without explicit intent-demonstration terms in the cost, "
                "Algorithm 1 enables the certain agent to influence the uncertain agent's belief and "
                "achieve lower task cost than passive game (Figure 6 (a),(b)).”")
H4_THETAS = ("0.3", "1.1")


@dataclass
class Claim:
    id: str
    claim: str
    metric: str
    values: dict
    holds: bool
    figure: str | None = None
    notes: list[str] = field(default_factory=list)
    paper_statement: str = ""        # the paper's words, quoted, with the section
    by_construction: bool = False    # the verdict follows from how the method is built
    by_construction_reason: str = ""
    companion: str | None = None     # id of the non-trivial check beside a by-construction claim


def shipped_config(name: str):
    """A shipped config (never a same-named file in the working folder)."""
    return load_config(config_folder() / name)


def run_shipped(name: str, parameters: dict | None = None, noise: dict | None = None,
                seed: int | None = None) -> ExperimentResult:
    """Run config ``name`` with extra scenario ``parameters`` merged over the config's and, if
    given, actuation noise σ per player and its seed."""
    cfg = shipped_config(name)
    cfg.parameters = {**cfg.parameters, **(parameters or {})}
    if noise is not None:
        cfg.noise.sigma = dict(noise)
    if seed is not None:
        cfg.noise.seed = seed
    return run_experiment(cfg, where=name)


def sweep_rows(name: str, out: Path, grid: dict | None = None,
               folder: str | None = None) -> tuple[list[dict], Path, dict]:
    """Run the sweep of config ``name`` (its grid updated by ``grid``) with the sweep machinery
    into ``out/folder``; returns the rows of the points whose result is valid (numbers parsed,
    empty cells None, see :func:`intentdemo.io.sweep_table.valid_rows`), the folder, and the
    points left out."""
    cfg = shipped_config(name)
    if grid:
        cfg.sweep.grid.update(grid)
    path = out / (folder or Path(name).stem)
    report = run_sweep(cfg, path, where=name)
    if report.failed:
        raise SolverError(f"{name}: sweep points failed: {report.failed}")
    rows, excluded = valid_rows(read_table(report.table, numbers=True))
    return rows, path, excluded


def exclusion(excluded: dict, rows: list[dict]) -> dict:
    """A claim's record of the sweep points it left out: how many of how many, and why."""
    points = len({r["point"] for r in rows}) + len(excluded)
    return {"count": len(excluded), "of": points,
            "diagnostics": {f"point {p}": codes for p, codes in excluded.items()}}


def exclusion_note(name: str, record: dict) -> str:
    """The claim's note on the points of sweep ``name`` it left out (:func:`exclusion`)."""
    reasons = "; ".join(f"{p}: {c or 'no code'}" for p, c in record["diagnostics"].items())
    return (f"{name}: {record['count']} of {record['of']} sweep points excluded from the statistics "
            f"because their result is not valid (valid: false)" + (f": {reasons}" if reasons else ""))


def by_value(rows: list[dict], key: str, model: str) -> dict:
    """{value of ``key``: [rows of ``model`` at that value]} in ascending order of the value."""
    groups: dict = {}
    for r in rows:
        if r["model"] == model:
            groups.setdefault(r[key], []).append(r)
    return dict(sorted(groups.items()))


def mean_std(rows: list[dict], key: str, col: str, model: str) -> dict:
    """{"x": values of key, "mean": […], "std": […], "n": [rows per value]} of column ``col``."""
    by = by_value(rows, key, model)
    vals = [np.array([r[col] for r in rs], float) for rs in by.values()]
    return {"x": list(by), "mean": [float(v.mean()) for v in vals], "std": [float(v.std()) for v in vals],
            "n": [len(rs) for rs in by.values()]}


def furniture_measures(res: ExperimentResult) -> dict:
    """Per model of a furniture-moving run (H4): the human's task cost, Σ_t (ψ_t − θ*)² of the table
    angle and the robot's belief error Σ_t ‖μ_t − θ*‖²."""
    target = float(res.scenario.theta_true[0])
    return {m: {"cost": float(r.total_cost[0]), "angle": float(np.sum((r.x[:, 2] - target) ** 2)),
                "belief": res.metrics[m]["estimates"]["robot"]["cumulative_squared_error"]}
            for m, r in res.runs.items()}


def h1_numbers(rows: list[dict]) -> dict:
    """H1's measures from the rows of a bimanual ratio sweep (one run per ratio): the right arm's
    steps to reach θ* per ratio (active, passive, complete) and the left arm's largest distance
    from its passive path."""
    col = "steps_to_reach.right"
    act, pas, com = (by_value(rows, "ratio", m) for m in ("active", "passive", "complete"))
    ratios = list(act)
    return {"ratio": ratios, "active": [act[r][0][col] for r in ratios],
            "passive": [pas[r][0][col] for r in ratios],
            "path_deviation_m": [act[r][0]["path_deviation"] for r in ratios],
            "complete": [com[r][0][col] for r in ratios]}


def h1_verdicts(numbers: dict) -> tuple[bool, bool, bool]:
    """(faster than passive at every ratio, steps non-increasing in the ratio, deviation
    increasing in the ratio) of :func:`h1_numbers`."""
    steps_a, deviation = numbers["active"], numbers["path_deviation_m"]
    return (all(a < p for a, p in zip(steps_a, numbers["passive"])),
            all(b <= a for a, b in zip(steps_a, steps_a[1:])),
            all(b > a for a, b in zip(deviation, deviation[1:])))


def regret_table(name: str, out: Path, keys: tuple[str, ...], combinations, grid: dict | None,
                 player: str = "human", folder: str | None = None) -> tuple[dict, dict]:
    """({combination of the values of ``keys``: {theta, n, active/passive mean and std of
    ``player``'s regret per θ*, game_time_s (mean), belief_error (the mean Σ_t‖θ̂ − θ*‖² per
    model, summed over the uncertain players), holds (H3: the active mean below passive at every
    θ*)}}, the invalid points left out) of config ``name``'s regret sweep (its grid updated by
    ``grid``)."""
    rows, _, excluded = sweep_rows(name, out, grid, folder)
    table = {}
    for combination in combinations:
        mine = [r for r in rows if tuple(r[k] for k in keys) == tuple(combination)]
        stats = {m: mean_std(mine, "parameters.theta", f"regret.{player}", m)
                 for m in ("active", "passive")}
        entry = {"theta": stats["active"]["x"], "n": stats["active"]["n"]}
        for model, st in stats.items():
            entry[model], entry[f"{model}_std"] = st["mean"], st["std"]
        entry["game_time_s"] = float(np.mean([r["solve_time_s"] for r in mine
                                              if r["model"] == "passive"]))
        entry["belief_error"] = {m: belief_error(mine, m) for m in ("active", "passive")}
        entry["holds"] = all(a < p for a, p in zip(entry["active"], entry["passive"]))
        table[tuple(combination)] = entry
    return table, exclusion(excluded, rows)


def belief_error(rows: list[dict], model: str) -> float:
    """The mean over ``model``'s rows of Σ_t‖θ̂ − θ*‖², summed over the uncertain players."""
    return float(np.mean([sum(v for k, v in r.items() if k.startswith("cumulative_squared_error."))
                          for r in rows if r["model"] == model]))


def planned_results(name: str, keys: tuple[str, ...], grid: dict | None = None):
    """(values of ``keys``, result) of every point of config ``name``'s sweep (its grid updated
    by ``grid``), run one after the other in this process."""
    cfg = shipped_config(name)
    if grid:
        cfg.sweep.grid.update(grid)
    for point in plan(cfg, name):
        run_cfg = from_dict(ExperimentConfig, point.config, point.where)
        yield tuple(point.values[k] for k in keys), run_experiment(run_cfg, point.where)


def furniture_table(name: str, keys: tuple[str, ...], grid: dict | None = None) -> dict:
    """{values of ``keys``: {θ*: the human's cost, Σ(ψ − θ*)² and Σ(μ − θ*)² per model, holds
    (H4: cost and angle lower under active at every θ*), belief_observation (the paper's: the
    belief error higher under active at 0.3, lower at 1.1), game_time_s (mean)}} of the
    furniture points of config ``name`` (θ* = 0.3 and 1.1 among them)."""
    table: dict = {}
    for key, res in planned_results(name, keys, grid):
        entry = table.setdefault(key, {})
        entry[float(res.scenario.theta_true[0])] = {m: v for m, v in furniture_measures(res).items()
                                                    if m != "complete"}
        entry.setdefault("game_time_s", []).append(res.timing["game_solve_s"])
    for entry in table.values():
        a, p = ({th: v[m] for th, v in entry.items() if th != "game_time_s"}
                for m in ("active", "passive"))
        entry["holds"] = all(a[th]["cost"] < p[th]["cost"] and a[th]["angle"] < p[th]["angle"]
                             for th in a)
        entry["belief_observation"] = (a[0.3]["belief"] > p[0.3]["belief"]
                                       and a[1.1]["belief"] < p[1.1]["belief"])
        entry["game_time_s"] = float(np.mean(entry["game_time_s"]))
    return table
