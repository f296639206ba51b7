"""One experiment end to end: scenario → game solve → belief system → demonstration solve →
closed-loop runs of the interaction models → metrics (Algorithm 1 and its baselines)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..games.belief_system import BeliefSystem, shared_belief_system
from ..games.equilibrium import GameSolution, check_constrained_structures, game_problem
from ..games.family import PolicyFamily, family_shape, grid_thetas, learner_families
from ..games.verified import solve_verified_game, solved
from ..io.errors import SolverError
from ..io.resources import check_memory
from ..model.interaction import MODELS
from ..model.scenario import Scenario, ScenarioNumbers, load_scenario, shared_scenario
from ..solvers.problem import build_seconds
from . import verify
from .config import ExperimentConfig, compiles, noise_sigma, theta_schedule, validate
from .demonstration import demonstrate, teaching_law
from .learners import InferThenDemonstrate, check_learner_models, learner_fits, learner_setup
from .metrics import run_metrics
from .result import ExperimentResult
from .simulate import simulate
from .verify import Diagnostic


def build_scenario(cfg: ExperimentConfig, where: str, numbers: ScenarioNumbers | None = None
                   ) -> Scenario:
    """The config's scenario; errors name the config file and key (``scenario``, ``parameters.<key>``).
    ``numbers``: those of this config's scenario, found before (a sweep's plan): the scenario
    is then not built again where one of its structure has been (:func:`~.model.scenario.shared_scenario`)."""
    scenario = None if numbers is None else shared_scenario(numbers)
    return scenario or load_scenario(cfg.scenario, cfg.parameters, where=where)


@dataclass
class Setup:
    """Steps 0–1 of an experiment: the scenario, θ*_t, noise, belief system and the game solve."""

    scenario: Scenario
    schedule: np.ndarray       # θ*_t, (T+1, d)
    sigma: np.ndarray          # actuation noise σ per player
    system: BeliefSystem
    game: GameSolution
    game_time_s: float         # the game at θ* and the learners' families
    families: list[PolicyFamily] | None = None  # uncertain players' families (None: the game's)
    diagnostics: list[Diagnostic] = field(default_factory=list)  # cost convexity, Nash test
    verify_time_s: float = 0.0

    @property
    def converged(self) -> bool:
        """Whether the game at θ* has a profile to play (:func:`~intentdemo.games.verified.solved`;
        else there is nothing to demonstrate or simulate)."""
        return solved(self.game.result)

    @property
    def z0(self) -> np.ndarray:
        return self.system.z0(theta_star=self.schedule[0])

    @property
    def params(self) -> np.ndarray:
        """p_t of the demonstration problem: the game policy and the learners' families."""
        return self.system.parameters(self.game.policy, self.families)


def belief_system(cfg: ExperimentConfig, scenario: Scenario, jit: bool,
                  families: list[PolicyFamily] | None) -> BeliefSystem:
    """The config's belief system of ``scenario``: (ρ1, ρ2), the shape of the learners' policy
    ``families`` (:func:`~intentdemo.games.family.learner_families`; None: the game's) and the
    compile flags; built once per scenario structure (:func:`~intentdemo.games.belief_system.shared_belief_system`)."""
    return shared_belief_system(scenario, cfg.rho1, cfg.rho2, jit=jit,
                                family_shape=family_shape(families), fast_math=cfg.solver.fast_math)


def prepare(cfg: ExperimentConfig, where: str, *, nlp: bool = False, jit: bool | None = None,
            numbers: ScenarioNumbers | None = None, require_convergence: bool = True) -> Setup:
    """Validate the config (again: it may have changed since it was built) and against the
    scenario (no solve before that), then solve the game at θ* (player 1's laws; verified,
    escaped and chosen among its starts: :func:`~intentdemo.games.verified.solve_verified_game`)
    and the learners' policy families (``solver.game.expansion``, ``learners_information``). The
    run's memory estimate (:func:`~intentdemo.io.resources.check_memory`; ``nlp``: an NLP is
    solved whatever the demonstration method) is checked before anything is built. ``jit``:
    whether to compile where ``solver.jit`` is unset (:func:`.config.compiles`); ``numbers``: of
    the scenario, found before (:func:`build_scenario`). A game that does not converge raises
    SolverError, or with ``require_convergence`` False is returned with its ``not_converged``
    error and no families (:attr:`Setup.converged`)."""
    validate(cfg, where)
    scenario = build_scenario(cfg, where, numbers)
    schedule = theta_schedule(cfg, scenario, where)
    sigma = noise_sigma(cfg, scenario, where)
    check_learner_models(cfg, scenario, where)
    check_memory(cfg, scenario, where, nlp=nlp)
    jit = compiles(cfg, jit)
    opt = cfg.solver.game
    if opt.expansion == "grid" and any(p.uncertain for p in scenario.players):
        grid_thetas(scenario, [j for j, p in enumerate(scenario.players) if p.uncertain], opt, where)
    problem = game_problem(scenario, jit=jit, fast_math=cfg.solver.fast_math)
    check_constrained_structures(opt, problem, where)
    t0 = time.perf_counter()
    diagnostics = verify.cost_convexity(scenario, problem, schedule[0], where)
    t_verify = time.perf_counter() - t0
    t0 = time.perf_counter()
    try:
        game = solve_verified_game(scenario, schedule[0], opt, problem, where)
    except SolverError as exc:
        raise verify.game_failure(exc, diagnostics, where) from None
    t_verify += game.search.check_time_s          # the Nash checks: verification, not solving
    if not solved(game.result):
        if require_convergence:
            raise SolverError(f"{where}: the complete-information game did not converge "
                              f"({game.result.reason})")
        return Setup(scenario, schedule, sigma, belief_system(cfg, scenario, jit, None), game,
                     time.perf_counter() - t0 - game.search.check_time_s, None,
                     diagnostics + verify.game_convergence(game), t_verify)
    families = learner_families(scenario, opt, problem, where,
                                node_time_s=game.result.time_s + game.gain.time_s,
                                theta=schedule[0])
    t_game = time.perf_counter() - t0 - game.search.check_time_s
    system = belief_system(cfg, scenario, jit, families)
    t0 = time.perf_counter()
    diagnostics += verify.equilibrium_search(scenario, game) + \
        verify.nash(scenario, problem, game, opt.constraint_tolerance)
    return Setup(scenario, schedule, sigma, system, game, t_game, families, diagnostics=diagnostics,
                 verify_time_s=t_verify + time.perf_counter() - t0)


def demonstration_check(setup: Setup, demo, cfg: ExperimentConfig) -> list[Diagnostic]:
    """The second-order check of player 1's demonstration solution (none without one)."""
    if demo is None:
        return []
    return verify.demonstration(setup.scenario, setup.system.problem, demo, setup.params, cfg.rho1)


def simulate_model(model: str, setup: Setup, truth: Setup | None, law, t_demo: float,
                   cfg: ExperimentConfig, where: str):
    """One interaction model's closed-loop run (and its teaching law). ``truth``: the learners'
    true model (the ``learners:`` key), None when it is the demonstrator's."""
    how = MODELS[model]
    learners = None if truth is None else (truth.system, truth.families)
    system, families, teaching, t_solve = setup.system, setup.families, law, t_demo
    if how.learner_model == "true":          # planned and tracked with the learners' true model
        t0, known = time.perf_counter(), truth or setup
        teaching = teaching_law(known, cfg, demonstrate(known, cfg, where), where)
        system, families, learners = known.system, known.families, None
        t_solve = time.perf_counter() - t0
    elif how.learner_model == "inferred":
        teaching = InferThenDemonstrate(setup, law, cfg, where)
    run = simulate(model, system, setup.game.policy, setup.schedule, teaching=teaching,
                   noise_sigma=setup.sigma, families=families, learners=learners,
                   rng=np.random.default_rng(cfg.noise.seed),
                   solve_time_s=setup.game_time_s + (t_solve if how.teaches else 0.0))
    return run, teaching


def expansion_nodes(scenario: Scenario, families: list[PolicyFamily] | None) -> list:
    """The θ of the learners' families' nodes: sorted numbers (d = 1), else the distinct θ
    vectors in the families' order."""
    if families is None:
        return []
    if scenario.d == 1:
        return sorted({float(th) for f in families for th in f.thetas.ravel()})
    return [list(th) for th in dict.fromkeys(tuple(map(float, th)) for f in families for th in f.thetas)]


def run_experiment(cfg: ExperimentConfig, where: str = "config", *, jit=None,
                   numbers: ScenarioNumbers | None = None) -> ExperimentResult:
    """Run every model of ``cfg``. Raises ConfigError before any solve, SolverError on failure.
    A game at θ* that does not converge is a result: no runs, its ``not_converged`` error
    (``valid`` false). ``jit``: how to compile the Functions where ``solver.jit`` is unset (a
    sweep's choice; default ``$INTENTDEMO_JIT``); the results are the same either way.
    ``numbers``: of the scenario, found before (a sweep's plan, :func:`build_scenario`)."""
    t_start, build_start = time.perf_counter(), build_seconds()
    setup = prepare(cfg, where, jit=jit, numbers=numbers, require_convergence=False)
    if not setup.converged:
        timing = {"game_solve_s": setup.game_time_s, "demonstration_solve_s": 0.0,
                  "game_iterations": setup.game.result.iterations, "demonstration_iterations": 0,
                  "verification_s": setup.verify_time_s, "build_s": build_seconds() - build_start,
                  "total_s": time.perf_counter() - t_start}
        return ExperimentResult(cfg, setup.scenario, setup.game, None, {}, {}, timing, None,
                                setup.diagnostics)
    truth = learner_setup(setup, cfg, where)
    demo, law, t_demo = None, None, 0.0
    # the models that teach with the config's law (not those planning with the learners' true model)
    if any(MODELS[m].teaches and MODELS[m].learner_model != "true" for m in cfg.models):
        t0 = time.perf_counter()
        demo = demonstrate(setup, cfg, where)
        law = teaching_law(setup, cfg, demo, where)
        t_demo = time.perf_counter() - t0
        setup.diagnostics += verify.violations(
            setup.scenario, demo.constraints, cfg.solver.demonstration.constraint_tolerance,
            "player 1's demonstration plan")
    runs, laws = {}, {}
    for model in cfg.models:
        runs[model], laws[model] = simulate_model(model, setup, truth, law, t_demo, cfg, where)
    fits = learner_fits(cfg, setup, truth, runs, laws, where)
    t0 = time.perf_counter()
    checked = truth or setup          # the learners' true belief dynamics
    diagnostics = setup.diagnostics + demonstration_check(setup, demo, cfg) + verify.closed_loops(
        setup.scenario, checked.system, setup.game, checked.params, runs,
        cfg.solver.demonstration_method, cfg.solver.game.constraint_tolerance)
    t_verify = setup.verify_time_s + time.perf_counter() - t0
    names = [p.name for p in setup.scenario.players]
    metrics = run_metrics(runs, names, [names[j] for j in setup.system.uncertain],
                          cfg.metrics.convergence_fraction)
    timing = {"game_solve_s": setup.game_time_s, "demonstration_solve_s": t_demo,
              "game_iterations": setup.game.result.iterations,
              "demonstration_iterations": demo.iterations if demo else 0,
              "demonstration_method": cfg.solver.demonstration_method,
              "theta_gain": cfg.solver.game.theta_gain, "theta_gain_s": setup.game.gain.time_s,
              "expansion": cfg.solver.game.expansion,
              "expansion_nodes": expansion_nodes(setup.scenario, setup.families),
              "verification_s": t_verify, "build_s": build_seconds() - build_start,
              "total_s": time.perf_counter() - t_start}
    grid = setup.families[0].report if setup.families else {}
    if grid and (setup.scenario.d > 1 or cfg.solver.game.grid_tolerance):
        timing["expansion_grid"] = grid
    return ExperimentResult(cfg, setup.scenario, setup.game, demo, runs, metrics, timing,
                            setup.families, diagnostics, fits)
