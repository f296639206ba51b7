"""``intentdemo reproduce``: every claim of the paper checked from the shipped configs
(``intentdemo.configs``, the repository's configs/).

Each check runs its experiments, draws one figure in the spirit of the paper's, and returns a
:class:`Claim` whose verdict ``holds`` is computed from the numbers it reports. The report is
``report.md`` (and ``report.html``) with the figures and the claims table, plus ``claims.json``
(``{"claims": [{"id", "claim", "metric", "values", "holds"}], "provenance"}``, with the
sha256 of every shipped config). ``--quick`` runs fewer sweep points.
"""

from __future__ import annotations

import html
import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import matplotlib.pyplot as plt
import numpy as np

from .catalog import config_folder, shipped_configs
from .config import load_config
from .errors import SolverError
from .experiment import ExperimentResult, run_experiment
from .plots import COLORS
from .provenance import config_sha256, provenance


@dataclass
class Claim:
    id: str
    claim: str
    metric: str
    values: dict
    holds: bool
    figure: str | None = None
    notes: list[str] = field(default_factory=list)


def _config(name: str):
    """A shipped config (never a same-named file in the working folder)."""
    return load_config(config_folder() / name)


def _run(name: str, parameters: dict | None = None) -> ExperimentResult:
    """Run config ``name``, with extra scenario ``parameters`` merged over the config's."""
    cfg = _config(name)
    cfg.parameters = {**cfg.parameters, **(parameters or {})}
    return run_experiment(cfg, where=name)


def _steps(res: ExperimentResult, model: str, player: str) -> list:
    return res.metrics[model]["estimates"][player]["steps_to_reach"]


def _sweep(name: str, out: Path, grid: dict | None = None) -> tuple[list[dict], Path]:
    """Run the sweep of config ``name`` (optionally on a smaller grid) with the sweep machinery;
    returns its table rows (numbers parsed) and its folder (aggregate plots inside)."""
    from .sweep import read_table, run_sweep
    cfg = _config(name)
    if grid:
        cfg.sweep.grid.update(grid)
    folder = out / Path(name).stem
    report = run_sweep(cfg, folder, where=name)
    if report.failed:
        raise SolverError(f"{name}: sweep points failed: {report.failed}")

    def number(v):
        try:
            return float(v)
        except (TypeError, ValueError):
            return v
    return [{k: number(v) for k, v in r.items()} for r in read_table(report.table)], folder


def _by(rows: list[dict], key: str, model: str) -> dict:
    """{value of ``key``: [rows of ``model`` at that value]} in ascending order of the value."""
    groups: dict = {}
    for r in rows:
        if r["model"] == model:
            groups.setdefault(r[key], []).append(r)
    return dict(sorted(groups.items()))


# -- H1: bi-manual manipulation, ratio sweep -------------------------------------------------------
def check_h1(out: Path, quick: bool) -> Claim:
    rows, folder = _sweep("h1_bimanual_ratio_sweep.yaml", out,
                          {"ratio": [0.5, 2.0, 8.0]} if quick else None)
    col = "steps_to_reach.right"
    act, pas, com = (_by(rows, "ratio", m) for m in ("active", "passive", "complete"))
    ratios = list(act)
    steps_a = [act[r][0][col] for r in ratios]
    steps_p = [pas[r][0][col] for r in ratios]
    deviation = [act[r][0]["path_deviation"] for r in ratios]
    faster = all(a < p for a, p in zip(steps_a, steps_p))
    monotone = all(b <= a for a, b in zip(steps_a, steps_a[1:]))
    exaggerates = all(b > a for a, b in zip(deviation, deviation[1:]))
    return Claim("H1", "Under Algorithm 1 the uncertain arm's estimate converges faster than under "
                 "passive for every ratio ρ2/ρ1 > 0, no slower as the ratio grows, while the certain "
                 "arm exaggerates its motion more (larger deviation from its passive path).",
                 "steps until |θ̂ − θ*| ≤ 10 % of its initial value, per ratio ρ2/ρ1; max distance of the "
                 "left arm's path from passive",
                 {"ratio": ratios, "active": steps_a, "passive": steps_p, "path_deviation_m": deviation,
                  "complete": [com[r][0][col] for r in ratios]},
                 faster and monotone and exaggerates, str((folder / "sweep_estimate_error.png").relative_to(out)),
                 notes=[f"faster than passive at every ratio: {faster}; step count non-increasing in the "
                        f"ratio: {monotone}; deviation increasing in the ratio: {exaggerates}"])


# -- H2: lunar lander, θ* switch ------------------------------------------------------------------
def check_h2(out: Path, quick: bool) -> Claim:
    res = _run("h2_lunar_lander.yaml")
    steps = {m: _steps(res, m, "autopilot") for m in ("active", "passive")}
    holds = all(a is not None and (p is None or a < p) for a, p in zip(steps["active"], steps["passive"]))
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.2))
    for model, run in res.runs.items():
        if model != "complete":
            ax1.plot(run.t, run.means[:, 0, 0], color=COLORS[model], label=model)
        ax2.plot(run.t, run.x[:, 0], color=COLORS[model], label=model)
    for ax in (ax1, ax2):
        ax.plot(run.t, run.theta_true[:, 0], "k--", label="θ*")
        ax.set_xlabel("time [s]")
    ax1.set_title("autopilot's estimate θ̂ (θ* switches at t = 20)")
    ax2.set_title("lander's horizontal position")
    ax1.legend()
    fig_path = _save(fig, out / "h2_lunar_lander.png")
    frac = res.config.metrics.convergence_fraction
    return Claim("H2", "The pre-computed teaching law π̄¹ conveys an unforeseen change of θ* faster "
                 "than the passive game, without recomputing π̄¹.",
                 f"steps until |θ̂ − θ*| ≤ {frac:g}·(jump), after t = 0 and after the switch at t = 20",
                 {**steps, "complete": _steps(res, "complete", "autopilot")},
                 holds, fig_path.name)


# -- H3: platooning, regret sweep ----------------------------------------------------------------
def check_h3(out: Path, quick: bool) -> Claim:
    grid = {"parameters.theta": [0.1, 0.5, 0.9], "parameters.start_seed": [0, 1]} if quick else None
    rows, folder = _sweep("h3_platooning_regret.yaml", out, grid)
    key = "parameters.theta"
    stats = {}
    for model in ("active", "passive", "complete"):
        by = _by(rows, key, model)
        stats[model] = {th: float(np.mean([r["regret.human"] for r in rs])) for th, rs in by.items()}
    thetas = list(stats["active"])
    holds = all(stats["active"][th] < stats["passive"][th] for th in thetas)
    n = len(_by(rows, key, "active")[thetas[0]])
    return Claim("H3", "The certain player lowers its task regret by teaching the uncertain AVs: "
                 "player 1's mean regret under active is below passive at every θ*.",
                 f"player 1's regret against the complete-information run, mean over {n} randomised "
                 "starts per θ*",
                 {"theta": thetas, **{m: [stats[m][th] for th in thetas] for m in stats}},
                 holds, str((folder / "sweep_metrics.png").relative_to(out)))


# -- H4: furniture moving, ρ2 = 0 -----------------------------------------------------------------
def check_h4(out: Path, quick: bool) -> list[Claim]:
    results = {th: _run(f"h4_furniture_theta_{th}.yaml") for th in ("0.3", "1.1")}
    fig, axes = plt.subplots(3, 2, figsize=(10, 7), sharex=True)
    cost, angle, belief = {}, {}, {}
    for col, (th, res) in enumerate(results.items()):
        target = float(th)
        cost[th] = {m: float(r.total_cost[0]) for m, r in res.runs.items()}
        angle[th] = {m: float(np.sum((r.x[:, 2] - target) ** 2)) for m, r in res.runs.items()}
        belief[th] = {m: res.metrics[m]["estimates"]["robot"]["cumulative_squared_error"]
                      for m in ("active", "passive")}
        for model, run in res.runs.items():
            c = COLORS[model]
            if model != "complete":
                mu, var = run.means[:, 0, 0], run.covs[:, 0, 0, 0]
                axes[0, col].plot(run.t, mu, color=c, label=model)
                axes[0, col].fill_between(run.t, mu - var, mu + var, color=c, alpha=0.2)
            axes[1, col].plot(run.t[:-1], run.stage_cost[:-1, 0], color=c, label=model)
            axes[2, col].plot(run.t, run.x[:, 2], color=c, label=model)
        for row in (0, 2):
            axes[row, col].axhline(target, ls="--", color="k")
        axes[0, col].set_title(f"θ* = {th}: robot's belief μ ± Σ")
        axes[1, col].set_title("human's stage cost")
        axes[2, col].set_title("table angle ψ")
        axes[2, col].set_xlabel("time [s]")
    axes[2, 0].legend(fontsize=8)
    fig_path = _save(fig, out / "h4_furniture.png").name
    task = all(cost[th]["active"] < cost[th]["passive"] for th in results) and \
        all(angle[th]["active"] < angle[th]["passive"] for th in results)
    slower_03 = belief["0.3"]["active"] > belief["0.3"]["passive"]
    faster_11 = belief["1.1"]["active"] < belief["1.1"]["passive"]
    authors = {}                        # the same with the authors' flipped cos-sign of ψ̇
    for th in results:
        res = _run(f"h4_furniture_theta_{th}.yaml", {"authors_angle_sign": True})
        authors[th] = {m: round(res.metrics[m]["estimates"]["robot"]["cumulative_squared_error"], 4)
                       for m in ("active", "passive")}
    return [
        Claim("H4", "With ρ2 = 0, Algorithm 1 still lowers the certain player's task cost below "
              "passive, and the table angle approaches θ* faster, for θ* = 0.3 and 1.1.",
              "human's total task cost; Σ_t (ψ_t − θ*)²",
              {f"cost θ*={th}": cost[th] for th in results} | {f"angle θ*={th}": angle[th] for th in results},
              task, fig_path),
        Claim("H4-belief", "The paper's observation: under active the robot's belief converges more "
              "slowly than passive at θ* = 0.3 (close to ψ₀ = 0.6) and faster at θ* = 1.1.",
              "Σ_t (μ_t − θ*)², active vs passive",
              {f"θ*={th}": belief[th] for th in results}, slower_03 and faster_11, fig_path,
              notes=[f"slower at 0.3: {slower_03}; faster at 1.1: {faster_11} (rigid-rod angle rate, "
                     "the default)",
                     f"with the authors' flipped cos-sign of the angle rate (parameter "
                     f"authors_angle_sign): Σ_t (μ_t − θ*)² = {authors}; the observation "
                     + ("appears" if authors["0.3"]["active"] > authors["0.3"]["passive"]
                        and authors["1.1"]["active"] < authors["1.1"]["passive"] else "does not appear")
                     + " there"]),
    ]


# -- Propositions 1 and 2 -------------------------------------------------------------------------
def check_prop1(out: Path, quick: bool) -> Claim:
    res = _run("prop1_lunar_lander.yaml")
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
    fig, ax = plt.subplots(figsize=(6, 3.2))
    for model, r in res.runs.items():
        ax.semilogy(r.t, np.linalg.norm(r.means[:, 0] - r.theta_true, axis=1) + 1e-16,
                    color=COLORS[model], label=f"{model} (Σ err² = {cum[model]:.4g})")
    ax.semilogy(run.t, err[0] * np.concatenate([[1], np.cumprod(bound)]), "k:", label="bound Π c_t")
    ax.set(xlabel="time [s]", title="Prop. 1: ‖θ̂_t − θ*‖ with ρ1 = 0")
    ax.legend(fontsize=8)
    return Claim("P1", "With a step size satisfying the condition, the teaching policy π¹(x; θ*) "
                 "contracts ‖θ̂ − θ*‖ by c = max_t σ_max(I − 2αK_θᵀK_θ) < 1 per step; the ρ1 = 0 "
                 "optimum does no worse.",
                 "c; max measured per-step ratio; Σ_t ‖θ̂_t − θ*‖² (active = optimum, passive = proof policy)",
                 {"c": float(bound.max()), "max_ratio_minus_bound": float(np.max(ratio - bound[ok])),
                  "active": cum["active"], "passive": cum["passive"]},
                 holds, _save(fig, out / "prop1.png").name)


def check_prop2(out: Path, quick: bool) -> Claim:
    res = _run("prop2_lunar_lander.yaml")
    J = {m: res.metrics[m]["total_cost"]["human"] for m in res.runs}
    holds = J["active"] < J["complete"]
    fig, ax = plt.subplots(figsize=(4.5, 3.2))
    ax.bar(list(J), list(J.values()), color=[COLORS[m] for m in J])
    ax.set(title="Prop. 2: player 1's task cost (θ̂₀ = θ*, ρ2 = 0)")
    return Claim("P2", "With ρ1 = 1, ρ2 = 0 and θ̂₀ = θ*, player 1's optimal active cost is strictly "
                 "below its complete-information cost.", "player 1's total task cost", J, holds,
                 _save(fig, out / "prop2.png").name)


CHECKS: list[Callable[[Path, bool], Claim | list[Claim]]] = [
    check_h1, check_h2, check_h3, check_h4, check_prop1, check_prop2]


# -- report ---------------------------------------------------------------------------------------
def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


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


def write_report(claims: list[Claim], out: Path, elapsed_s: float, quick: bool) -> Path:
    rows = ["| id | claim | metric | measured | holds |", "|---|---|---|---|---|"]
    cell = lambda text: text.replace("|", "\\|")  # noqa: E731
    rows += [f"| {c.id} | {cell(c.claim)} | {cell(c.metric)} | {cell(_fmt(c.values))} | "
             f"{'yes' if c.holds else '**no**'} |" for c in claims]
    body = [f"# Paper claims, checked{' (quick run)' if quick else ''}", "",
            f"{sum(c.holds for c in claims)} of {len(claims)} claims hold; run time {elapsed_s:.1f} s. "
            "Each verdict is computed from the numbers in its row.", "", *rows, ""]
    for c in claims:
        body += [f"## {c.id}", "", c.claim, "", f"*Metric:* {c.metric}. *Measured:* {_fmt(c.values)}. "
                 f"*Holds:* {'yes' if c.holds else 'no'}.", ""]
        body += [f"- {n}" for n in c.notes] + ([""] if c.notes else [])
        if c.figure:
            body += [f"![{c.id}]({c.figure})", ""]
    md = out / "report.md"
    md.write_text("\n".join(body))
    table = "".join(f"<tr><td>{c.id}</td><td>{html.escape(c.claim)}</td><td>{html.escape(c.metric)}</td>"
                    f"<td>{html.escape(_fmt(c.values))}</td><td>{'yes' if c.holds else '<b>no</b>'}</td></tr>"
                    for c in claims)
    figs = "".join(f"<h2>{c.id}</h2><p>{html.escape(c.claim)}</p><img src='{c.figure}'>"
                   for c in claims if c.figure)
    (out / "report.html").write_text(
        "<!doctype html><meta charset='utf-8'><title>intentdemo claims</title>"
        "<style>td,th{border:1px solid #999;padding:4px}table{border-collapse:collapse}</style>"
        f"<h1>Paper claims</h1><table><tr><th>id</th><th>claim</th><th>metric</th><th>measured</th>"
        f"<th>holds</th></tr>{table}</table>{figs}")
    configs = {name: config_sha256(load_config(path).to_dict())
               for name, path in shipped_configs().items()}
    (out / "claims.json").write_text(json.dumps({
        "claims": [{k: v for k, v in asdict(c).items() if k in ("id", "claim", "metric", "values", "holds")}
                   for c in claims],
        "provenance": provenance(None) | {"config_sha256": configs}}, indent=1))
    return md


def reproduce(out: Path, quick: bool = False, checks=None) -> list[Claim]:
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
