"""The iLQ approximation against the exact NLP (``intentdemo compare CONFIG``).

Both solve player 1's demonstration problem (paper eq. (1)) over z = (x, beliefs, θ*) from
z̄_0 = (x₀, priors, θ*_0) with the same game policies p_t: iLQR (:mod:`~intentdemo.solvers.ilqr`) and the
multiple-shooting NLP (:mod:`~intentdemo.solvers.nlp`) from each selected start. Reported: objectives and
their relative gap (J_iLQ − J_NLP)/|J_NLP| (≥ 0 when the NLP found the better plan), Ipopt
status, KKT error, iterations and wall time per start, the largest constraint violation, the
largest trajectory difference, what the NLP enforces that iLQR cannot (player 1's control
bounds, path constraints, and iLQR's violation of them), and the closed-loop use of the NLP plan
(TV-LQR feedback about it, receding-horizon re-solves) against iLQR's feedback law. Player 1's
hard constraints (``sc.constraint``) both enforce: the NLP as constraints, iLQR by its
augmented Lagrangian to ``solver.demonstration.constraint_tolerance`` (below the NLP's
``constraint_tolerance`` the objectives are comparable).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..experiment.config import ExperimentConfig
from ..experiment.demonstration import demonstrate, ilqr_law
from ..experiment.pipeline import demonstration_check, prepare
from ..experiment.simulate import simulate
from ..experiment.verify import (Diagnostic, bound_violations, constraint_violations, divergence,
                                 hard_constraints, report_lines, valid)
from ..games.belief_system import BeliefSystem
from ..games.equilibrium import GameSolution
from ..io.errors import ConfigError, IntentDemoError, SolverError
from ..io.provenance import provenance
from ..io.results import json_safe
from ..io.runs import Run
from ..model.scenario import Scenario
from ..solvers.ilqr import ILQRResult
from ..solvers.nlp import DemonstrationNLP, NLPResult, RecedingHorizon, feedback_policy, solve_nlp


@dataclass
class Comparison:
    config: ExperimentConfig
    scenario: Scenario
    system: BeliefSystem
    game: GameSolution
    ilq: ILQRResult
    nlp: dict[str, NLPResult]        # start -> result (failed solves included, converged False)
    best: str                        # the converged start with the lowest objective
    constraints: dict
    closed_loop: dict[str, Run] = field(default_factory=dict)
    receding: RecedingHorizon | None = None
    build_time_s: float = 0.0
    diagnostics: list[Diagnostic] = field(default_factory=list)  # :mod:`~intentdemo.experiment.verify`

    @property
    def relative_gap(self) -> float:
        """(J_iLQ − J_NLP)/|J_NLP| at the best NLP start."""
        return _gap(self.ilq.cost, self.nlp[self.best].cost)


def run_comparison(cfg: ExperimentConfig, where: str = "config") -> Comparison:
    """Solve the demonstration problem by iLQR and by the NLP from every start in ``cfg.compare``.
    The checks of a run come first: a config with a ``sweep`` block is refused (compare one
    problem: a point, or the base config with ``sweep={}``), and so is a problem that a run
    would find invalid before the NLP (a non-convex cost, no local Nash equilibrium, no strict
    minimum of the demonstration problem): there is nothing to compare the NLP with."""
    if cfg.sweep.active:
        raise ConfigError(f"{where}: the config has a 'sweep' block; intentdemo compare solves one "
                          "demonstration problem: remove the block or compare the base config with "
                          "--set 'sweep={}' (and a point's keys, e.g. --set rho2=4); sweep with "
                          f"'intentdemo sweep {where}'")
    setup = prepare(cfg, where, nlp=True)
    scenario, schedule, sigma, system, game = (setup.scenario, setup.schedule, setup.sigma,
                                               setup.system, setup.game)
    problem, params, z0 = system.problem, setup.params, setup.z0
    ilq = demonstrate(setup, cfg, where)
    checks = setup.diagnostics + demonstration_check(setup, ilq, cfg)
    if not valid(checks):
        raise IntentDemoError(f"{where}: not compared: a run of this config is invalid before any "
                              "NLP (intentdemo run gives the same errors):\n"
                              + "\n".join(report_lines(checks, "error")))
    kw = system.nlp_constraints()
    t0 = time.perf_counter()
    nlp = DemonstrationNLP(problem, options=cfg.solver.nlp, **kw)
    nlp.solver(False), nlp.solver(True)
    build = time.perf_counter() - t0
    results = {s: solve_nlp(nlp, z0, params=params, init=guess)
               for s, guess in initial_guesses(nlp, setup, cfg, ilq).items()}
    good = {s: r for s, r in results.items() if r.converged}
    if not good:
        raise SolverError(f"{where}: the NLP converged from no start: "
                          + "; ".join(r.reason for r in results.values()))
    best = min(good, key=lambda s: good[s].cost)
    ilq_violation, ilq_where = nlp.violation(ilq.X, ilq.U, z0, params)
    other_bounds = [p for p in scenario.control_bounds if p != scenario.players[0].name]
    hard = {"hard_constraints": [c.name for c in system.constraints]} if system.constraints else {}
    constraints = {
        "control_bounds": kw["control_bounds"] is not None,
        "path_constraints": [name for name, *_ in scenario.path_constraints],
        **hard,
        "enforced_by": "control bounds: iLQR (box-constrained) and the NLP; "
                       + ("hard constraints: iLQR (augmented Lagrangian, to "
                          "solver.demonstration.constraint_tolerance) and the NLP; " if hard else "")
                       + "path constraints: the NLP only",
        "ilq_max_violation": ilq_violation, "ilq_violation_in": ilq_where,
        "not_enforced": [f"control bounds of '{p}' (its controls are the game policy, not a decision "
                         "of player 1)" for p in other_bounds],
    }
    comp = Comparison(cfg, scenario, system, game, ilq, results, best, constraints, build_time_s=build)
    runs = {"ilq": ilqr_law(setup, ilq)}
    if "tvlqr" in cfg.compare.closed_loop:
        runs["tvlqr"] = feedback_policy(problem, good[best].X, good[best].U, params)
    if "receding" in cfg.compare.closed_loop:
        comp.receding = RecedingHorizon(nlp, params, good[best])
        runs["receding"] = comp.receding
    for name, teaching in runs.items():
        comp.closed_loop[name] = simulate("active", system, game.policy, schedule, teaching=teaching,
                                          noise_sigma=sigma, rng=np.random.default_rng(cfg.noise.seed),
                                          families=setup.families)
    comp.diagnostics = checks + [
        Diagnostic("warning", "check_not_converged", r.reason, model=f"nlp {s}", value=r.iterations)
        for s, r in results.items() if not r.converged]
    comp.diagnostics += divergence(scenario, game, comp.closed_loop) + bound_violations(
        scenario, comp.closed_loop, {"ilq": "ilqr", "tvlqr": "nlp", "receding": "nlp_receding"}) \
        + hard_constraints(scenario, game, comp.closed_loop, cfg.solver.game.constraint_tolerance)
    return comp


def initial_guesses(nlp: DemonstrationNLP, setup, cfg: ExperimentConfig, ilq: ILQRResult) -> dict:
    """The NLP starts of ``compare.starts`` by name: cold and warm (:meth:`DemonstrationNLP.start_from`),
    ``passive`` (the passive model's controls u¹ = π¹(x; θ*) rolled out) and ``perturbed_k``
    (iLQR's controls plus N(0, (s·RMS of each component)²) with s = ``perturbation_scale``, seeded
    by ``compare.seed``), k = 0 … ``perturbations`` − 1."""
    z0, params, system = setup.z0, setup.params, setup.system
    guesses = {}
    for start in cfg.compare.starts:
        if start == "passive":
            run = simulate("passive", system, setup.game.policy, setup.schedule, families=setup.families)
            U = run.u[:, setup.scenario.control_slices()[0]]
            guesses[start] = nlp.rollout_start(z0, params, U, start)
        elif start == "perturbed":
            rng = np.random.default_rng(cfg.compare.seed)
            scale = cfg.compare.perturbation_scale * np.sqrt(np.mean(ilq.U ** 2, axis=0))
            for k in range(cfg.compare.perturbations):
                U = ilq.U + scale * rng.standard_normal(ilq.U.shape)
                guesses[f"perturbed_{k}"] = nlp.rollout_start(z0, params, U, f"perturbed_{k}")
        else:
            guesses[start] = nlp.start_from(start, z0, params, ilq)
    return guesses


def best_found(c: "Comparison") -> dict:
    """The best objective over every converged start, and whether iLQR's optimum is it: iLQR's
    cost is within the NLP's tolerance of the best (relative 1e-8, at least 1e-8 absolute),
    or None when iLQR violates the NLP's constraints (its objective is then not comparable)."""
    best = c.nlp[c.best]
    tol = 1e-8 * max(1.0, abs(best.cost))
    comparable = c.constraints["ilq_max_violation"] <= c.config.solver.nlp.constraint_tolerance
    objectives = sorted(r.cost for r in c.nlp.values() if r.converged)
    distinct = [J for k, J in enumerate(objectives) if k == 0 or J - objectives[k - 1] > 1e-6 * max(1.0, abs(J))]
    return {"best_objective": best.cost, "best_start": c.best,
            "ilq_is_best": bool(c.ilq.cost <= best.cost + tol) if comparable else None,
            "starts_converged": sum(r.converged for r in c.nlp.values()), "starts": len(c.nlp),
            "distinct_objectives": distinct}


def run_violation(scenario: Scenario, run: Run) -> tuple[float, str]:
    """Largest violation of any declared control bound or path constraint along an executed run
    (:func:`~intentdemo.experiment.verify.constraint_violations`), and which one."""
    worst = max(constraint_violations(scenario, run), key=lambda v: v[2], default=None)
    return (0.0, "none") if worst is None else (worst[2], f"{worst[0]} (first at t = {worst[3]})")


def _gap(J_ilq: float, J_nlp: float) -> float:
    return (J_ilq - J_nlp) / abs(J_nlp) if J_nlp != 0 else J_ilq - J_nlp


def _max_difference(a, b) -> float:
    """max over t of |z_t − z'_t| and |u¹_t − u¹'_t| (all components)."""
    return float(max(np.max(np.abs(a.X - b.X)), np.max(np.abs(a.U - b.U))))


def comparison_dict(c: Comparison) -> dict:
    """The content of comparison.json (docs/comparison.md)."""
    best = c.nlp[c.best]
    nlp = {}
    for s, r in c.nlp.items():
        nlp[s] = {"objective": r.cost, "iterations": r.iterations, "time_s": r.time_s,
                  "status": r.status, "success": r.converged,
                  "max_constraint_violation": r.max_constraint_violation,
                  "kkt_error": r.kkt_error,
                  "relative_gap_to_ilq": _gap(c.ilq.cost, r.cost) if r.converged else None,
                  "max_difference_to_ilq": _max_difference(r, c.ilq),
                  "message": "" if r.converged else r.reason}
    names = [p.name for p in c.scenario.players]
    closed = {}
    for name, run in c.closed_loop.items():
        viol, where = run_violation(c.scenario, run)
        closed[name] = {"total_cost": dict(zip(names, run.total_cost.tolist())),
                        "action_time_median_s": float(np.median(run.action_time_s)),
                        "action_time_max_s": float(np.max(run.action_time_s)),
                        "max_constraint_violation": viol, "violation_in": where}
    if c.receding is not None and "receding" in closed:
        closed["receding"].update(iterations=c.receding.iterations,
                                  solve_time_s=c.receding.solve_time_s)
    return json_safe({
        "scenario": c.scenario.name, "config_source": c.scenario.source, "horizon": c.scenario.horizon,
        "rho1": c.config.rho1, "rho2": c.config.rho2, "nz": c.system.nz,
        "ilq": {"objective": c.ilq.cost, "iterations": c.ilq.iterations, "time_s": c.ilq.time_s,
                "status": c.ilq.status},
        "nlp": nlp, "nlp_build_time_s": c.build_time_s, **best_found(c),
        "relative_gap": c.relative_gap,
        "max_trajectory_difference": _max_difference(best, c.ilq),
        "max_state_difference": float(np.max(np.abs(best.X - c.ilq.X))),
        "max_control_difference": float(np.max(np.abs(best.U - c.ilq.U))),
        "constraints": c.constraints, "closed_loop": closed,
        "provenance": provenance(c.config.to_dict()),
        "valid": valid(c.diagnostics), "diagnostics": [d.to_dict() for d in c.diagnostics],
    })


def summary(c: Comparison, d: dict) -> str:
    """A short table for the terminal (``d``: the comparison's :func:`comparison_dict`)."""
    lines = [f"scenario {c.scenario.name}: demonstration problem, T = {c.scenario.horizon}, "
             f"nz = {c.system.nz}; NLP build {c.build_time_s:.2f} s",
             f"{'solver':<22}{'objective':>20}{'iterations':>12}{'time [ms]':>12}{'max viol':>11}  status",
             f"{'iLQR':<22}{c.ilq.cost:>20.12g}{c.ilq.iterations:>12d}{c.ilq.time_s * 1e3:>12.2f}"
             f"{c.constraints['ilq_max_violation']:>11.1e}  {c.ilq.status}"]
    for s, r in c.nlp.items():
        lines.append(f"{'NLP ' + s:<22}{r.cost:>20.12g}{r.iterations:>12d}{r.time_s * 1e3:>12.2f}"
                     f"{r.max_constraint_violation:>11.1e}  {r.status}")
    lines.append(f"relative gap (J_iLQ − J_NLP)/|J_NLP| = {d['relative_gap']:.3e} (best start "
                 f"{c.best}); max trajectory difference {d['max_trajectory_difference']:.3e}")
    verdict = {True: "yes", False: "NO", None: "not comparable (iLQR violates the constraints)"}
    lines.append(f"best objective over {d['starts_converged']} of {d['starts']} converged starts: "
                 f"{d['best_objective']:.12g} ({c.best}), {len(d['distinct_objectives'])} distinct; "
                 f"iLQR's optimum is the best: {verdict[d['ilq_is_best']]}")
    tol = c.config.solver.nlp.constraint_tolerance
    if c.constraints["ilq_max_violation"] > tol:
        what = ("keeps hard constraints to solver.demonstration.constraint_tolerance only and "
                "cannot enforce path constraints" if "hard_constraints" in c.constraints
                else "cannot enforce path constraints")
        lines.append(f"iLQR {what}: it violates them by "
                     f"{c.constraints['ilq_max_violation']:.3g} ({c.constraints['ilq_violation_in']}),"
                     " so its objective is not comparable")
    if c.closed_loop:
        p1 = c.scenario.players[0].name
        lines.append("closed loop (active): " + ", ".join(
            f"{k} cost {v['total_cost'][p1]:.6g} ({v['action_time_median_s'] * 1e3:.2f} ms/action"
            + (f", violation {v['max_constraint_violation']:.2g})" if v["max_constraint_violation"] > tol
               else ")") for k, v in d["closed_loop"].items()))
    return "\n".join(lines)
