"""One experiment end to end: scenario → game solve → belief system → demonstration solve →
closed-loop runs of the interaction models → metrics (Algorithm 1 and its baselines)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .belief_system import BeliefSystem
from .config import ExperimentConfig, noise_sigma, theta_schedule
from .errors import SolverError
from .game import GameSolution, solve_game
from .metrics import run_metrics
from .scenario import Scenario, load_scenario
from .simulate import Run, simulate
from .solvers.ilqr import ILQRResult, ilqr


@dataclass
class ExperimentResult:
    config: ExperimentConfig
    scenario: Scenario
    game: GameSolution
    demonstration: ILQRResult | None
    runs: dict[str, Run]
    metrics: dict
    timing: dict = field(default_factory=dict)


def build_scenario(cfg: ExperimentConfig, where: str) -> Scenario:
    return load_scenario(cfg.scenario, cfg.parameters, where=f"{where}: key 'scenario'")


def run_experiment(cfg: ExperimentConfig, where: str = "config") -> ExperimentResult:
    """Run every model of ``cfg``. Raises ConfigError before any solve, SolverError on failure."""
    t_start = time.perf_counter()
    scenario = build_scenario(cfg, where)
    schedule = theta_schedule(cfg, scenario, where)
    sigma = noise_sigma(cfg, scenario, where)
    system = BeliefSystem(scenario, cfg.rho1, cfg.rho2)
    t0 = time.perf_counter()
    game = solve_game(scenario, theta=schedule[0], options=cfg.solver.game)
    t_game = time.perf_counter() - t0
    if not game.result.converged:
        raise SolverError(f"{where}: the complete-information game did not converge "
                          f"({game.result.reason})")
    demo, t_demo = None, 0.0
    if "active" in cfg.models:
        t0 = time.perf_counter()
        demo = ilqr(system.problem, system.z0(theta_star=schedule[0]), game.policy.flat(),
                    cfg.solver.demonstration)
        t_demo = time.perf_counter() - t0
        if not demo.converged:
            raise SolverError(f"{where}: player 1's demonstration problem did not converge "
                              f"({demo.reason})")
    runs = {}
    for model in cfg.models:
        runs[model] = simulate(model, system, game.policy, schedule,
                               teaching=demo.policy if demo else None, noise_sigma=sigma,
                               rng=np.random.default_rng(cfg.noise.seed),
                               solve_time_s=t_game + (t_demo if model == "active" else 0.0))
    names = [p.name for p in scenario.players]
    metrics = run_metrics(runs, names, [names[j] for j in system.uncertain],
                          cfg.metrics.convergence_fraction)
    timing = {"game_solve_s": t_game, "demonstration_solve_s": t_demo,
              "game_iterations": game.result.iterations,
              "demonstration_iterations": demo.iterations if demo else 0,
              "total_s": time.perf_counter() - t_start}
    return ExperimentResult(cfg, scenario, game, demo, runs, metrics, timing)
