"""``intentdemo reproduce``: every claim of the paper checked from the shipped configs
(``intentdemo.configs``, the repository's configs/).

Each check runs its experiments, draws one figure laid out like the paper's
(:mod:`intentdemo.figures.reproduce`, from the results it keeps in ``runs/`` and its sweep folders, so
``intentdemo plot REPORT_DIR`` re-draws them without solving), and returns
:class:`Claim` s whose verdict ``holds`` is computed from the numbers they report. A claim carries
the paper's own words (``paper_statement``, quoted with its section) and says whether its verdict
follows from the method's construction (``by_construction`` with the reason), in which case a
non-trivial companion check is run where one exists (``companion``: its id). The report is
``report.md`` (and ``report.html``) with the figures and the claims table, plus ``claims.json``
(``{"claims": [one object per claim with the fields of :class:`Claim`], "provenance"}``,
with the sha256 of every shipped config). ``--quick`` runs fewer sweep points and noise seeds.
"""

from __future__ import annotations

import html
import json
import time
from dataclasses import asdict
from pathlib import Path
from typing import Callable

import numpy as np

from ..experiment.config import compiles, load_config
from ..experiment.pipeline import belief_system, run_experiment
from ..experiment.result import ExperimentResult
from ..figures.reproduce import RUNS, draw
from ..games.equilibrium import game_problem, solve_game
from ..io.catalog import shipped_configs
from ..io.errors import ConfigError
from ..io.provenance import config_sha256, provenance
from ..io.results import json_safe
from ..model.scenario import load_scenario
from ..solvers.ilqr import solve_ilqr
from .belief_models import check_belief_models
from .information import check_information
from .intents_2d import check_intents_2d
from .claims import (BY_CONSTRUCTION_RHO2_0, H3_STATEMENT, H4_STATEMENT, H4_THETAS, Claim, by_value,
                     exclusion, exclusion_note, furniture_measures, h1_numbers, h1_verdicts,
                     mean_std, run_shipped, shipped_config, sweep_rows)

# Actuation noise σ of the companion checks (per control component and step, every player),
# chosen once as about 10 % of the scenario's RMS passive control (platooning 0.03–0.6,
# furniture 0.05–0.6 m/s, lunar lander 0.7–4.8 m/s²); never tuned to a verdict.
NOISE_SIGMA = {"platooning": 0.05, "furniture": 0.05, "lunar_lander": 0.5}
ACTION_TIME_LIMIT_S = 0.1     # the paper's "each action within 0.1 seconds" (H1)


def _kept(name: str, out: Path) -> ExperimentResult:
    """Run config ``name`` and keep its results in ``out/runs/<name>``, from which the report's
    figures are drawn (its per-run figures on demand: ``intentdemo plot``)."""
    res = run_shipped(name)
    res.config.plots = False
    res.save(out / RUNS / Path(name).stem)
    return res


def _steps(res: ExperimentResult, model: str, player: str) -> list:
    return res.metrics[model]["estimates"][player]["steps_to_reach"]


def demonstration_cost_of(res: ExperimentResult, model: str) -> float:
    """Player 1's demonstration objective J_demo evaluated at ``model``'s executed controls u¹
    (open loop from z₀, the experiment's own belief system): with ρ2 = 0 and the passive run it
    equals the passive task cost, so the passive controls are a feasible point of the problem."""
    system = belief_system(res.config, res.scenario, compiles(res.config), res.families)
    prob, params = system.problem, system.parameters(res.game.policy, res.families)
    T = prob.horizon
    U = res.runs[model].u[:, res.scenario.control_slices()[0]]
    X, U = prob.rollout(system.z0(theta_star=res.runs[model].theta_true[0]), U, np.zeros((T + 1, prob.n)), np.zeros((T, prob.m, prob.n)),
                        np.zeros((T, prob.m)), params)
    return float(prob.costs(X, U, params)[0])


# -- H1: bi-manual manipulation ------------------------------------------------------------------
H1_STATEMENT = ("Sec. VI-A, H1: “Uncertain agents coordinating under Algorithm 1 reduce uncertainty "
                "faster than passive game-theoretic models that do not account for agent learning.” "
                "Results: “As the weight increases, the certain agent deliberately exaggerates its "
                "motion to make its goal more obvious”")


def check_h1(out: Path, quick: bool) -> list[Claim]:
    rows, folder, excluded = sweep_rows("h1_bimanual_ratio_sweep.yaml", out,
                                    {"ratio": [0.5, 2.0, 8.0]} if quick else None)
    left_out = exclusion(excluded, rows)
    numbers = h1_numbers(rows)
    faster, monotone, exaggerates = h1_verdicts(numbers)
    claims = [Claim(
        "H1", "Under Algorithm 1 the uncertain arm's estimate converges faster than under "
        "passive for every ratio ρ2/ρ1 > 0, no slower as the ratio grows, while the certain "
        "arm exaggerates its motion more (larger deviation from its passive path).",
        "steps until |θ̂ − θ*| ≤ 10 % of its initial value, per ratio ρ2/ρ1; max distance of the "
        "left arm's path from passive",
        {**numbers, "excluded_invalid_points": left_out},
        faster and monotone and exaggerates, draw("h1_bimanual", out),
        notes=[f"faster than passive at every ratio: {faster}; step count non-increasing in the "
               f"ratio: {monotone}; deviation increasing in the ratio: {exaggerates}",
               exclusion_note(folder.name, left_out)],
        paper_statement=H1_STATEMENT)]
    return claims + [check_h1_noise(out, quick), check_h1_action_time(out, quick)]


def check_h1_noise(out: Path, quick: bool) -> Claim:
    grid = {"ratio": [0.5, 2.0, 8.0], "noise.seed": list(range(5))} if quick else None
    rows, folder, excluded = sweep_rows("h1_bimanual_noise.yaml", out, grid)
    cfg = shipped_config("h1_bimanual_noise.yaml")
    col, horizon = "steps_to_reach.right", load_scenario(cfg.scenario).horizon
    never = sum(r[col] is None for r in rows if r["model"] != "complete")
    for r in rows:                      # an estimate that never reached 10 % counts as T + 1 steps
        if r[col] is None:
            r[col] = horizon + 1
    stats = {m: mean_std(rows, "ratio", col, m) for m in ("active", "passive")}
    ratios = stats["active"]["x"]
    holds = all(a < p for a, p in zip(stats["active"]["mean"], stats["passive"]["mean"]))
    paired = by_value(rows, "ratio", "active"), by_value(rows, "ratio", "passive")
    wins = [float(np.mean([a[col] < p[col] for a, p in zip(paired[0][r], paired[1][r])])) for r in ratios]
    values = {"ratio": ratios, "active_mean": stats["active"]["mean"], "active_std": stats["active"]["std"],
              "passive_mean": stats["passive"]["mean"], "passive_std": stats["passive"]["std"],
              "fraction_of_seeds_active_faster": wins, "never_reached": never,
              "excluded_invalid_points": exclusion(excluded, rows)}
    return Claim(
        "H1-noise", "Under actuation noise on both arms the uncertain arm's estimate still converges "
        "faster under Algorithm 1 than under passive, on average over the noise seeds, at every ratio.",
        f"steps until |θ̂ − θ*| ≤ 10 % (mean ± std over {max(stats['active']['n'])} noise seeds; an "
        "estimate that never gets there counts as T + 1)",
        values, holds, draw("h1_noise", out, {"H1-noise": values}),
        notes=[f"noise: σ = {cfg.noise.sigma} m/s per velocity component and step (configs/"
               f"h1_bimanual_noise.yaml); sweep tables in {folder.name}/",
               exclusion_note(folder.name, values["excluded_invalid_points"])],
        paper_statement="Sec. VI-A, H1 results: “a certain agent can robustly guide the learning of an "
        "uncertain agent, even under actuation noise, where the dynamics are less predictable.”")


def check_h1_action_time(out: Path, quick: bool) -> Claim:
    """The executed feedback law's per-action time and, separately, a full re-plan's time (the
    game and the demonstration problem re-solved from a state reached along the run)."""
    cfg = shipped_config("h1_bimanual_ratio_sweep.yaml")
    cfg.rho2 = cfg.rho1 * 1.0
    res = run_experiment(cfg, where="h1_bimanual_ratio_sweep.yaml (ratio 1)")
    run, sc = res.runs["active"], res.scenario
    system, gp = belief_system(cfg, sc, compiles(cfg), res.families), game_problem(sc)
    replans = []
    steps = (0, sc.horizon // 3, 2 * sc.horizon // 3) * (1 if quick else 3)
    for k, t in enumerate((0,) + steps):          # the first re-plan (lazy set-up) is not timed
        z = system.z0(run.x[t], run.theta_true[t], list(run.means[t]))
        t0 = time.perf_counter()
        game = solve_game(sc, theta=run.theta_true[t], x0=run.x[t], options=cfg.solver.game, problem=gp)
        solve_ilqr(system.problem, z, params=system.parameters(game.policy, res.families),
                   options=cfg.solver.demonstration)
        if k:
            replans.append(time.perf_counter() - t0)
    act = run.action_time_s
    values = {"action_time_median_s": float(np.median(act)), "action_time_max_s": float(np.max(act)),
              "replan_time_median_s": float(np.median(replans)), "replan_time_max_s": float(np.max(replans)),
              "limit_s": ACTION_TIME_LIMIT_S}
    holds = values["action_time_max_s"] < ACTION_TIME_LIMIT_S
    replan_ok = values["replan_time_max_s"] < ACTION_TIME_LIMIT_S
    return Claim(
        "H1-time", "Each action of the certain arm is produced within 0.1 s.",
        "wall time per action of the executed feedback law π̄¹ (median, max over the run); separately "
        "the time of a full re-plan (game + demonstration solve over the horizon T from a state "
        "reached along the run, Functions already built)", values, holds,
        notes=[f"the paper computes π̄¹ once and executes it as a feedback law: one action is an "
               f"affine map (max {values['action_time_max_s'] * 1e6:.0f} µs here)",
               f"a full re-plan takes {values['replan_time_median_s'] * 1e3:.1f} ms (median, max "
               f"{values['replan_time_max_s'] * 1e3:.1f} ms): "
               + ("also within" if replan_ok else "NOT within") + " 0.1 s on this machine, for this "
               "LQ scenario (T = 30); measured on a shared machine, so the times are upper bounds"],
        paper_statement="Sec. VI-A, H1 results: “Algorithm 1 computes these feedback intent-demonstration "
        "actions in real time, generating each action within 0.1 seconds.”")


# -- H2: lunar lander, θ* switch ------------------------------------------------------------------
def check_h2(out: Path, quick: bool) -> Claim:
    res = _kept("h2_lunar_lander.yaml", out)
    steps = {m: _steps(res, m, "autopilot") for m in ("active", "passive")}
    holds = all(a is not None and (p is None or a < p) for a, p in zip(steps["active"], steps["passive"]))
    frac = res.config.metrics.convergence_fraction
    return Claim("H2", "The pre-computed teaching law π̄¹ conveys an unforeseen change of θ* faster "
                 "than the passive game, without recomputing π̄¹.",
                 f"steps until |θ̂ − θ*| ≤ {frac:g}·(jump), after t = 0 and after the switch at t = 20",
                 {**steps, "complete": _steps(res, "complete", "autopilot")},
                 holds, draw("h2_lunar_lander", out),
                 paper_statement="Sec. VI-A, H2: “The pre-computed intent demonstration feedback policy "
                 "π̄¹_t can efficiently convey the certain player's unforeseen changes in its intent "
                 "without the need of recomputing π̄¹_t.” Results: “the autopilot's belief rapidly "
                 "converges toward the initial target θ* = 25 during the interval t ∈ [0, 20], and then "
                 "adjusts efficiently to the updated human-preferred destination θ* = 50 when t ≥ 20.”")


# -- H3: regret in both environments ----------------------------------------------------------------
H3_ENVIRONMENTS = {   # environment -> (config, player 1, all players)
    "platooning": ("h3_platooning_regret.yaml", "human", ("human", "av2", "av3")),
    "lunar_lander": ("h3_lunar_lander_regret.yaml", "human", ("human", "autopilot")),
}


def _h3_grid(env: str, quick: bool, noise: bool) -> dict | None:
    grid = {}
    if env == "platooning":
        if quick:
            grid = {"parameters.theta": [0.1, 0.5, 0.9],
                    "parameters.start_seed": [0, 1] if not noise else [-1]}
        elif noise:
            grid = {"parameters.start_seed": [-1]}
    elif quick:
        grid = {"parameters.theta": [5.0, 20.0, 35.0, 50.0]}
    if noise:
        players = H3_ENVIRONMENTS[env][2]
        grid.update({f"noise.sigma.{p}": [NOISE_SIGMA[env]] for p in players})
        grid["noise.seed"] = list(range(3 if quick else 10))
    return grid or None


def _regret_sweeps(out: Path, quick: bool, noise: bool) -> dict:
    """{environment: (rows, folder, excluded points)} of the H3 regret sweeps (with actuation noise: the nominal
    start and noise seeds instead of randomised starts)."""
    found = {}
    for env, (name, _, _) in H3_ENVIRONMENTS.items():
        folder = Path(name).stem + ("_noise" if noise else "")
        found[env] = sweep_rows(name, out, _h3_grid(env, quick, noise), folder)
    return found


def _regret_claim(out: Path, sweeps: dict, noise: bool) -> tuple[dict, bool, str, list[str]]:
    """(values per environment, verdict, figure, notes on the excluded sweep points)."""
    values, holds, notes = {}, True, []
    for env, (rows, folder, excluded) in sweeps.items():
        _, p1, players = H3_ENVIRONMENTS[env]
        stats = {m: mean_std(rows, "parameters.theta", f"regret.{p1}", m) for m in ("active", "passive")}
        ok = all(a < p for a, p in zip(stats["active"]["mean"], stats["passive"]["mean"]))
        holds = holds and ok
        values[env] = {"theta": stats["active"]["x"], "samples_per_theta": stats["active"]["n"],
                       **{f"{m}_{k}": stats[m][k] for m in stats for k in ("mean", "std")},
                       "player1_lower_at_every_theta": ok,
                       "excluded_invalid_points": exclusion(excluded, rows)}
        notes.append(exclusion_note(folder.name, values[env]["excluded_invalid_points"]))
    return values, holds, draw("h3_regret_noise" if noise else "h3_regret", out), notes


def check_h3(out: Path, quick: bool) -> list[Claim]:
    sweeps = _regret_sweeps(out, quick, noise=False)
    values, holds, fig, excluded_notes = _regret_claim(out, sweeps, noise=False)
    feasible = {}
    for env, (name, p1, _) in H3_ENVIRONMENTS.items():
        res = run_shipped(name)
        feasible[env] = {"J_demo(U_passive)": demonstration_cost_of(res, "passive"),
                         "J_passive": res.metrics["passive"]["total_cost"][p1]}
        values[env]["feasible_point"] = feasible[env]
    main = Claim(
        "H3", "In both environments (platooning, lunar lander) player 1's mean regret under active "
        "is below passive at every θ* (ρ1 = 1, ρ2 = 0).",
        "player 1's regret against the complete-information run, mean ± std over the runs per θ* "
        "(platooning: randomised starts; lunar lander: one deterministic run)",
        values, holds, fig, paper_statement=H3_STATEMENT, by_construction=True,
        by_construction_reason=BY_CONSTRUCTION_RHO2_0, companion="H3-noise",
        notes=[f"{env}: J_demo(U_passive) = {f['J_demo(U_passive)']:.6g}, passive task cost "
               f"{f['J_passive']:.6g} (base config)" for env, f in feasible.items()] + excluded_notes)
    noisy = _regret_sweeps(out, quick, noise=True)
    nvalues, nholds, nfig, nexcluded_notes = _regret_claim(out, noisy, noise=True)
    companion = Claim(
        "H3-noise", "Companion of H3: with actuation noise on every player (the same noise sequence "
        "for the three models), player 1's mean regret under active is still below passive at "
        "every θ*, in both environments.",
        f"player 1's regret, mean ± std over noise seeds per θ*; σ per control component: "
        f"{ {env: NOISE_SIGMA[env] for env in H3_ENVIRONMENTS} }",
        nvalues, nholds, nfig, paper_statement=H3_STATEMENT,
        notes=["not by construction: the noisy passive controls are not a feasible point of the "
               "noise-free demonstration problem the teaching law was computed for, and the "
               "feedback laws (not only the plans) decide the costs", *nexcluded_notes])
    return [main, companion]


# -- H4: furniture moving, ρ2 = 0 -----------------------------------------------------------------
def check_h4(out: Path, quick: bool) -> list[Claim]:
    results = {th: _kept(f"h4_furniture_theta_{th}.yaml", out) for th in H4_THETAS}
    cost, angle, belief, feasible = {}, {}, {}, {}
    for th, res in results.items():
        measures = furniture_measures(res)
        cost[th] = {m: v["cost"] for m, v in measures.items()}
        angle[th] = {m: v["angle"] for m, v in measures.items()}
        belief[th] = {m: measures[m]["belief"] for m in ("active", "passive")}
        feasible[th] = demonstration_cost_of(res, "passive")
    fig_path = draw("h4_furniture", out)
    x0 = results["0.3"].scenario.parameters["x0"]
    task = all(cost[th]["active"] < cost[th]["passive"] for th in results)
    closer = all(angle[th]["active"] < angle[th]["passive"] for th in results)
    slower_03 = belief["0.3"]["active"] > belief["0.3"]["passive"]
    faster_11 = belief["1.1"]["active"] < belief["1.1"]["passive"]
    geometry = _h4_geometry(out, quick, x0)
    claims = [
        Claim("H4", "With ρ2 = 0, Algorithm 1 lowers the certain player's task cost below passive, for "
              "θ* = 0.3 and 1.1.", "human's total task cost",
              {f"θ*={th}": cost[th] for th in results}
              | {f"J_demo(U_passive) θ*={th}": feasible[th] for th in results},
              task, fig_path, paper_statement=H4_STATEMENT, by_construction=True,
              by_construction_reason=BY_CONSTRUCTION_RHO2_0, companion="H4-noise"),
        Claim("H4-angle", "With ρ2 = 0 the table angle approaches θ* faster under Algorithm 1 than "
              "passive, for θ* = 0.3 and 1.1.", "Σ_t (ψ_t − θ*)²",
              {f"θ*={th}": angle[th] for th in results}, closer, fig_path,
              paper_statement="Sec. VI-A, H4 results: “the real furniture angle always converges faster "
              "to θ* under Algorithm 1 (plot (c))”"),
        Claim("H4-belief", "The paper's observation: under active the robot's belief converges more "
              "slowly than passive at θ* = 0.3 (close to ψ₀ = 0.6) and faster at θ* = 1.1.",
              "Σ_t (μ_t − θ*)², active vs passive", {f"θ*={th}": belief[th] for th in results}
              | {"robot start p^R_0": x0[:2], "sensitivity": geometry["values"]},
              slower_03 and faster_11, geometry["figure"],
              notes=[f"slower at 0.3: {slower_03}; faster at 1.1: {faster_11}, in the authors' "
                     f"geometry (rigid rod, p^R_0 = ({x0[0]:g}, {x0[1]:g}))", *geometry["notes"]],
              paper_statement="Sec. VI-A, H4 results: “we observe that when θ* = 0.3, the uncertain "
              "agent's belief converges more slowly than in the baseline (top plot (a)). This stems "
              "from the initial condition: since the initial angle θ_0 = 0.6 is already close to "
              "θ* = 0.3, the certain agent conserves effort by prioritizing task completion over "
              "correcting the uncertain agent's belief. When the initial and desired angles differ "
              "greatly, however, it becomes worthwhile for the certain agent to guide belief alignment”"),
    ]
    return claims + [check_h4_noise(out, quick)]


def _h4_geometry(out: Path, quick: bool, x0: list) -> dict:
    """The authors' angle sign is the rigid rod mirrored (y → −y): their run from (x, −y) is the
    rigid rod's from (x, y). Measured here, and both H4 belief verdicts over p^R_y0 ∈ [−2, 2]."""
    mirror = {"x0": [x0[0], -x0[1], x0[2]], "authors_angle_sign": True}
    worst = 0.0
    for th in H4_THETAS:
        a, b = run_shipped(f"h4_furniture_theta_{th}.yaml", mirror), run_shipped(f"h4_furniture_theta_{th}.yaml")
        for m in a.runs:
            ra, rb = a.runs[m], b.runs[m]
            diffs = [ra.x - rb.x * [1, -1, 1], ra.u - rb.u * [1, -1, 1, -1], ra.means - rb.means,
                     ra.stage_cost - rb.stage_cost] + ([] if ra.covs is None else [ra.covs - rb.covs])
            worst = max(worst, max(float(np.max(np.abs(d))) for d in diffs))
    ys = np.linspace(-2, 2, 5 if quick else 9)
    ratio = {th: [] for th in H4_THETAS}
    for y in ys:
        for th in H4_THETAS:
            e = furniture_measures(run_shipped(f"h4_furniture_theta_{th}.yaml",
                                               {"x0": [x0[0], float(y), x0[2]]}))
            ratio[th].append(e["active"]["belief"] / e["passive"]["belief"])
    slower = [r > 1 for r in ratio["0.3"]]
    faster = [r < 1 for r in ratio["1.1"]]
    holds_where = [f"{y:g}" for y, s, f in zip(ys, slower, faster) if s and f]
    values = {"p^R_y0": ys.tolist(), "active/passive θ*=0.3": ratio["0.3"],
              "active/passive θ*=1.1": ratio["1.1"], "slower at 0.3": slower,
              "faster at 1.1": faster, "mirror_max_difference": worst}
    figure = draw("h4_geometry", out, {"H4-belief": {"sensitivity": values, "robot start p^R_0": x0[:2]}})
    return {"figure": figure, "values": values,
            "notes": [f"the authors' angle rate (cos term of ψ̇ with the opposite sign) is the same "
                      f"rigid rod with ψ measured clockwise, i.e. the mirror image y → −y; costs and "
                      f"the Kalman update (likelihood covariance I) are invariant under it, so their "
                      f"run from ({x0[0]:g}, {-x0[1]:g}) is the rigid rod's from ({x0[0]:g}, "
                      f"{x0[1]:g}): largest difference over states, controls (y mirrored), μ, Σ and "
                      f"costs in all three models, both θ*: {worst:.1e}. The sign is a labelling "
                      "inconsistency, not different physics",
                      "what decides the observation is the side the robot approaches from (the paper "
                      "never gives p^R_0): both verdicts hold for p^R_y0 ∈ {"
                      + ", ".join(holds_where) + "}; 'faster at θ* = 1.1' holds for "
                      + ("every" if all(faster) else "some") + " p^R_y0 scanned"]}


def check_h4_noise(out: Path, quick: bool) -> Claim:
    seeds = range(5 if quick else 20)
    sigma = {p: NOISE_SIGMA["furniture"] for p in ("human", "robot")}
    values, holds = {}, True
    for th in H4_THETAS:
        costs = {"active": [], "passive": []}
        for seed in seeds:
            res = run_shipped(f"h4_furniture_theta_{th}.yaml", noise=sigma, seed=seed)
            for m in costs:
                costs[m].append(float(res.runs[m].total_cost[0]))
        a, p = np.array(costs["active"]), np.array(costs["passive"])
        values[f"θ*={th}"] = {"active_mean": float(a.mean()), "active_std": float(a.std()),
                              "passive_mean": float(p.mean()), "passive_std": float(p.std()),
                              "fraction_of_seeds_active_lower": float(np.mean(a < p))}
        holds = holds and a.mean() < p.mean()
    return Claim(
        "H4-noise", "Companion of H4: with actuation noise on both players (the same sequence for "
        "every model) the human's mean task cost under active is still below passive, for θ* = 0.3 "
        "and 1.1.", f"human's total task cost, mean ± std over {len(seeds)} noise seeds, σ = "
        f"{NOISE_SIGMA['furniture']} m/s per velocity component and step", values, holds,
        paper_statement=H4_STATEMENT,
        notes=["not by construction: the teaching law was computed for the noise-free problem; the "
               "noisy passive controls are not a feasible point of it"])


# -- Propositions 1 and 2 -------------------------------------------------------------------------
def check_prop1(out: Path, quick: bool) -> Claim:
    res = _kept("prop1_lunar_lander.yaml", out)
    sc = res.scenario
    alpha = sc.players[1].estimator.step
    K = res.game.theta_gain(sc, 0)
    bound = np.array([np.linalg.norm(np.eye(sc.d) - 2 * alpha * k.T @ k, 2) for k in K])
    run = res.runs["passive"]
    err = np.linalg.norm(run.means[:, 0] - run.theta_true, axis=1)
    ok = err[:-1] > 1e-6 * err[0]
    ratio = err[1:][ok] / err[:-1][ok]
    cum = {m: res.metrics[m]["estimates"]["autopilot"]["cumulative_squared_error"] for m in res.runs}
    holds = bool(bound.max() < 1 and np.all(ratio <= bound[ok] + 1e-7) and cum["active"] <= cum["passive"])
    values = {"c": float(bound.max()), "max_ratio_minus_bound": float(np.max(ratio - bound[ok])),
              "active": cum["active"], "passive": cum["passive"], "c_t": bound.tolist()}
    return Claim("P1", "With a step size satisfying the condition, the teaching policy π¹(x; θ*) "
                 "contracts ‖θ̂ − θ*‖ by c = max_t σ_max(I − 2αK_θᵀK_θ) < 1 per step; the ρ1 = 0 "
                 "optimum does no worse.",
                 "c; max measured per-step ratio; Σ_t ‖θ̂_t − θ*‖² (active = optimum, passive = proof policy)",
                 values, holds, draw("prop1", out, {"P1": values}),
                 paper_statement="Sec. V-A, Proposition 1: “Pick a step size α ∈ (0, 1) such that the "
                 "largest singular value of (I − αK_θᵀK_θ) is less than 1, ∀t ≤ T. Then, there exists "
                 "a linear intent demonstration policy u¹_t = π̄¹_t(x_t, θ̂_t; θ*) such that "
                 "‖θ̂ʲ_{t+1} − θ*‖ < c‖θ̂ʲ_t − θ*‖”",
                 by_construction=True, by_construction_reason=(
                     "a theorem: with u¹ = π¹(x; θ*) the error map is e⁺ = (I − 2αK_θᵀK_θ)e for any "
                     "linear π¹, and the ρ1 = 0 optimum is no worse than that feasible policy; the "
                     "check verifies the implementation, which tests/test_lunar_lander.py compares "
                     "with an independent numpy equilibrium and dense-QP optimum"))


def check_prop2(out: Path, quick: bool) -> Claim:
    res = _kept("prop2_lunar_lander.yaml", out)
    J = {m: res.metrics[m]["total_cost"]["human"] for m in res.runs}
    holds = J["active"] < J["complete"]
    return Claim("P2", "With ρ1 = 1, ρ2 = 0 and θ̂₀ = θ*, player 1's optimal active cost is strictly "
                 "below its complete-information cost.", "player 1's total task cost", J, holds,
                 draw("prop2", out),
                 paper_statement="Sec. V-A, Proposition 2: “Let ρ1 = 1 and ρ2 = 0. [...] suppose that "
                 "there exists a stage t < T such that the Jacobian of the cost-to-go function c̃¹_{t:T} "
                 "[...] with respect to the control ũ¹_{t:T} is nonzero, then, the optimal cost of player "
                 "1 in (1) is strictly lower than its optimal cost in the complete information game.”",
                 by_construction=True, by_construction_reason=(
                     "a theorem: with θ̂₀ = θ* the complete-information controls are feasible in the "
                     "demonstration problem at the complete-information cost (≤ by construction); "
                     "strictness follows from the Jacobian condition, which "
                     "tests/test_lunar_lander.py checks against an independent dense QP"))


CHECKS: list[Callable[[Path, bool], Claim | list[Claim]]] = [
    check_h1, check_h2, check_h3, check_h4, check_prop1, check_prop2, check_belief_models,
    check_intents_2d, check_information]


def named_checks(names: list[str] | None, where: str = "--only") -> list:
    """The checks called ``names`` (their function names without ``check_``: h1, …, belief_models,
    intents_2d, information), in :data:`CHECKS` order; all of them for None. ConfigError for an unknown name."""
    if names is None:
        return list(CHECKS)
    known = {c.__name__.removeprefix("check_"): c for c in CHECKS}
    unknown = [n for n in names if n not in known]
    if unknown:
        raise ConfigError(f"{where}: unknown check '{unknown[0]}' (checks: {', '.join(known)})")
    return [c for name, c in known.items() if name in names]


# -- report ---------------------------------------------------------------------------------------
def _fmt(values) -> str:
    def one(v):
        if isinstance(v, float):
            return f"{v:.4g}"
        if isinstance(v, list):
            return "[" + ", ".join(one(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{" + ", ".join(f"{k}: {one(x)}" for k, x in v.items()) + "}"
        return "–" if v is None else str(v)
    return "; ".join(f"{k}: {one(v)}" for k, v in values.items())


def _construction(c: Claim) -> str:
    if not c.by_construction:
        return "no"
    return "**yes**" + (f" (companion: {c.companion})" if c.companion else "")


def write_report(claims: list[Claim], out: Path, elapsed_s: float, quick: bool) -> Path:
    rows = ["| id | claim | holds | by construction | measured |", "|---|---|---|---|---|"]
    cell = lambda text: text.replace("|", "\\|")  # noqa: E731
    rows += [f"| {c.id} | {cell(c.claim)} | {'yes' if c.holds else '**no**'} | {_construction(c)} | "
             f"{cell(_fmt(c.values))} |" for c in claims]
    n_bc = sum(c.by_construction for c in claims)
    body = [f"# Paper claims, checked{' (quick run)' if quick else ''}", "",
            f"{sum(c.holds for c in claims)} of {len(claims)} claims hold; run time {elapsed_s:.1f} s. "
            "Each verdict is computed from the numbers in its row. "
            f"{n_bc} verdicts follow from the method's construction (flagged, with the reason); "
            "their non-trivial companion checks are separate rows.", "", *rows, ""]
    for c in claims:
        body += [f"## {c.id}", "", f"> {c.paper_statement}", "", f"*Checked:* {c.claim}", "",
                 f"*Metric:* {c.metric}. *Measured:* {_fmt(c.values)}. "
                 f"*Holds:* {'yes' if c.holds else 'no'}.", ""]
        if c.by_construction:
            body += [f"*By construction:* {c.by_construction_reason}"
                     + (f" Companion check: {c.companion}." if c.companion else ""), ""]
        body += [f"- {n}" for n in c.notes] + ([""] if c.notes else [])
        if c.figure:
            body += [f"![{c.id}]({c.figure})", ""]
    md = out / "report.md"
    md.write_text("\n".join(body))
    table = "".join(f"<tr><td>{c.id}</td><td>{html.escape(c.claim)}</td><td>{'yes' if c.holds else '<b>no</b>'}"
                    f"</td><td>{'<b>yes</b>' if c.by_construction else 'no'}</td>"
                    f"<td>{html.escape(_fmt(c.values))}</td></tr>" for c in claims)
    sections = "".join(
        f"<h2>{c.id}</h2><blockquote>{html.escape(c.paper_statement)}</blockquote><p>{html.escape(c.claim)}</p>"
        + (f"<p><i>By construction:</i> {html.escape(c.by_construction_reason)}</p>" if c.by_construction else "")
        + "".join(f"<p>{html.escape(n)}</p>" for n in c.notes)
        + (f"<img src='{c.figure}'>" if c.figure else "") for c in claims)
    (out / "report.html").write_text(
        "<!doctype html><meta charset='utf-8'><title>intentdemo claims</title>"
        "<style>td,th{border:1px solid #999;padding:4px}table{border-collapse:collapse}</style>"
        f"<h1>Paper claims</h1><table><tr><th>id</th><th>claim</th><th>holds</th><th>by construction</th>"
        f"<th>measured</th></tr>{table}</table>{sections}")
    configs = {name: config_sha256(load_config(path).to_dict())
               for name, path in shipped_configs().items()}
    (out / "claims.json").write_text(json.dumps(json_safe({
        "claims": [asdict(c) for c in claims],
        "provenance": provenance(None) | {"config_sha256": configs}}), indent=1, ensure_ascii=False))
    return md


def reproduce(out: Path, quick: bool = False, checks=None) -> list[Claim]:
    """Run ``checks`` (default :data:`CHECKS`) into ``out`` and write the report."""
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    claims = []
    for check in checks or CHECKS:
        t0 = time.perf_counter()
        found = check(out, quick)
        for claim in found if isinstance(found, list) else [found]:
            print(f"{claim.id:>9}: {'holds' if claim.holds else 'DOES NOT HOLD'}  "
                  f"({time.perf_counter() - t0:.1f} s)  {_fmt(claim.values)}")
            claims.append(claim)
    write_report(claims, out, time.perf_counter() - start, quick)
    return claims
