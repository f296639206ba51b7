"""Step 1 of Algorithm 1: the complete-information Nash game, solved over x̃ = (x, θ).

``solver.game.information`` chooses the equilibrium: ``feedback`` (FNE, the paper's: the
coupled Riccati recursion) or ``open_loop`` (OLNE: each player commits to a control sequence
from x̃₀; the coupled open-loop recursion of :mod:`~intentdemo.solvers.lq.open_loop`). Either
way the solution is one affine law per player, for the OLNE its feedback realisation (the
subgame OLNE from every (t, x̃), so its θ-columns are the OLNE's θ-derivative;
docs/information.md), and everything below holds for both. ``learners_information`` lets the
uncertain players assume the other structure (their policy family, :mod:`.family`).

θ is appended to the state with constant dynamics θ⁺ = θ, so every player's policy is a feedback
law in x̃: πⁱ_t(x; θ) = ūⁱ_t − Pⁱ_t (x̃ − x̃̄_t), and ∂πⁱ/∂θ = −Pⁱ_t[:, θ] is read off the gains.
For an LQ game (linear f, costs quadratic in (x, u, θ)) this is exact for every x and θ: one
Riccati pass solves the game "for all intents". For a nonlinear game it is iLQGames' local
equilibrium at the nominal θ̄, and the policy at another θ is the first-order expansion
πⁱ_t(x; θ̂) = ūⁱ_t − Pⁱ_t (x̃ − x̃̄_t) around (x̃̄_t, ū_t), the paper's (and the authors' code's)
construction. Where that expansion is exact, and where not (tests/test_ilqgames.py):

* exact for every x and θ: LQ games — the gains do not depend on the nominal;
* exact to first order (−P_θ = the derivative of the re-solved equilibrium law at x̄_t): games
  with linear dynamics in which no player's first-order conditions involve another player's
  nominal-dependent gain, e.g. non-quadratic costs where player 1's problem does not depend on
  the others (a one-player problem, iLQR);
* not exact, even to first order: nonlinear dynamics (the LQ step uses the Jacobians of f, not
  its curvature weighted by the costates) and non-quadratic costs coupled through the others'
  feedback gains (those gains enter each player's conditions and change with the nominal). Then
  −P_θ is the θ-gain of the local LQ game, not ∂π/∂θ of the nonlinear equilibrium: on the
  furniture game the finite-difference derivative of the re-solved law differs from it by up to
  68 % (θ* = 1.1) and 27 % (θ* = 0.3) of max |P_θ|, with the same sign at every step;
* beyond first order the expansion's error is O(|θ̂ − θ̄|²) in every case but the LQ one.

Hard constraints (``sc.constraint``, docs/constraints.md) are constraints of this problem on
x̃ = (x, θ); with any, the game is solved by the augmented-Lagrangian iLQGames
(:func:`~intentdemo.solvers.augmented_lagrangian.solve_constrained_ilqgames`): the AL feedback
equilibrium at the result's final penalties μ, whose gains are those of the augmented LQ game
(feedback only: an open-loop game under hard constraints is refused, naming the key).

:func:`solve_game` is one solve; the experiment's game at θ* is solved by
:func:`.verified.solve_verified_game`: verified by the second-order Nash check, saddle points
escaped (``solver.game.escape_attempts``), several starts (``solver.game.starts``) and one of the
distinct verified equilibria chosen by ``solver.game.selection`` (without hard constraints: a
constrained game is solved once and checked by its constrained best responses).

``solver.game.theta_gain`` chooses the θ-columns: ``lq`` (default, −P_θ as above), ``implicit``
(the exact derivative of the iLQGames fixed point; ``implicit_gmres`` the same by GMRES) or
``fd`` (finite differences of re-solves),
see :mod:`.sensitivity`; the policy's θ-columns are then −K, so every consumer of the law sees
the chosen gain. ``solver.game.expansion`` chooses where the learners' family is expanded
(:mod:`.family`).
"""

from __future__ import annotations


from dataclasses import dataclass, field, fields, replace
from typing import Any

import casadi as ca
import numpy as np

from ..io.errors import ConfigError
from ..io.resources import RecentCache
from ..solvers.augmented_lagrangian import (ALSettings, ConstrainedGameOptions,
                                            ConstrainedGameResult, solve_constrained_ilqgames)
from ..solvers.policy import AffinePolicy
from ..model.scenario import Scenario
from .sensitivity import THETA_GAINS, ThetaGain, theta_gain
from ..solvers.ilqgames import ILQGamesOptions, ILQGamesResult, solve_ilqgames
from ..solvers.compiled import jit_default
from ..solvers.nash_check import EquilibriumCheck
from ..solvers.problem import INFORMATION, ILQProblem


EXPANSIONS = ("truth", "prior", "grid")
GRID_PREDICTORS = ("neighbour", "tangent")
#: the rules choosing one of several verified equilibria (:mod:`.verified`)
SELECTIONS = ("lowest_total_cost", "first", "closest_to_warm_start")


@dataclass
class GameOptions(ConstrainedGameOptions):
    """``solver.game``: the iLQGames settings, those of the augmented-Lagrangian outer loop
    (used when the scenario declares hard constraints), the information structure, the θ-gain
    and the learners' policy family."""

    information: str = "feedback"      #: the equilibrium the players play: feedback (FNE: the coupled Riccati recursion, the paper's) or open_loop (OLNE: each player commits to a control sequence from x₀; its policy is the OLNE's feedback realisation, docs/information.md)
    learners_information: str | None = None  #: the equilibrium the uncertain players assume (their policy family: what they act with and read player 1's actions through): feedback or open_loop; unset (null): the same as information
    theta_gain: str = "lq"             #: ∂π/∂θ of the equilibrium: lq (−P_θ of the local LQ game, the paper's), implicit (exact derivative of the iLQGames fixed point, by the tangent sweep), implicit_gmres (the same by GMRES: the fallback), fd (central differences of warm-started re-solves); under hard constraints each of the augmented-Lagrangian fixed point with its multipliers and penalties fixed (docs/constraints.md)
    expansion: str = "truth"           #: where the learners' policies πʲ(x; θ̂) are expanded: truth (the equilibrium at θ*, the paper's), prior (at each uncertain player's prior mean), grid (tensor-product cubic Hermite in θ between equilibria on a grid of grid_nodes knots per component)
    grid_nodes: int = 9                #: K, the grid's knots per θ component (≥ 2; K^d nodes); with grid_tolerance the start of its bisections
    grid_sigmas: float = 3.0           #: the grid spans prior mean ± grid_sigmas·σ₀ in every component (Gaussian beliefs; union over the uncertain players)
    grid_range: list[Any] = field(default_factory=list)  #: the grid's [lo, hi] (d = 1) or one [lo, hi] per θ component ([[lo₁, hi₁], [lo₂, hi₂]]); overrides grid_sigmas; needed for point estimates
    grid_tolerance: float = 0.0        #: bisect the grid's axes until the family's estimated action error (relative to the uncertain players' largest control, against the games solved at the new knots) is below this; 0: the grid_nodes as given. The estimate is in results.json (timing.expansion_grid)
    grid_max_nodes: int = 100          #: refuse a grid (before its solves, or a bisection) that would need more nodes than this
    grid_predictor: str = "neighbour"  #: how a grid node's solve starts: neighbour (its neighbour's controls, the grid of before), tangent (continuation: the neighbours' controls extrapolated, or interpolated between two, along their fixed-point tangents dŪ/dθ; iLQGames corrects)
    escape_attempts: int = 3           #: where the second-order Nash check fails (a saddle point, a profitable unilateral deviation), at most this many escapes: the failing player's best response to its local optimum, iLQGames restarted from it, verified again (0: report the failure)
    starts: int = 1                    #: iLQGames starts, each verified (and escaped): zero controls, then the warm start (warm_start_theta), then perturbed ones; the distinct verified equilibria are reported and one is chosen by ``selection``
    selection: str = "lowest_total_cost"  #: which verified equilibrium the run uses when the starts find several: lowest_total_cost (Σᵢ Jⁱ), first (the first start's: zero controls), closest_to_warm_start (the smallest L∞ state distance to the warm start's equilibrium)
    warm_start_theta: list[float] = field(default_factory=list)  #: θ̄ of a game solved from zero controls whose equilibrium is the second start (e.g. the previous θ* of a sweep: continuation); needs starts ≥ 2
    perturbation_scale: float = 1.0    #: σ of the perturbed starts, relative to the RMS of the first start's equilibrium controls per control component
    perturbation_seed: int = 0         #: seed of the perturbed starts

    def validate(self, where: str = "solver.game") -> None:
        """A ConfigError naming the key for a setting outside its range."""
        for key, value, known in (("information", self.information, INFORMATION),
                                  ("learners_information", self.learners_structure, INFORMATION),
                                  ("theta_gain", self.theta_gain, THETA_GAINS),
                                  ("expansion", self.expansion, EXPANSIONS),
                                  ("grid_predictor", self.grid_predictor, GRID_PREDICTORS),
                                  ("selection", self.selection, SELECTIONS)):
            if value not in known:
                raise ConfigError(f"{where}: key 'solver.game.{key}': unknown value '{value}' "
                                  f"(use {', '.join(known)})")
        if self.warm_start_theta and self.starts < 2:
            raise ConfigError(f"{where}: key 'solver.game.warm_start_theta' is the second start: "
                              f"set solver.game.starts ≥ 2 (got {self.starts})")
        if self.selection == "closest_to_warm_start" and not self.warm_start_theta:
            raise ConfigError(f"{where}: key 'solver.game.selection': closest_to_warm_start needs "
                              "the warm start's θ̄ in solver.game.warm_start_theta")
        # grid_nodes ≥ 2, grid_sigmas > 0, grid_tolerance in [0, 1), grid_max_nodes ≥ 1: config.RANGES
        ranges = self.grid_range
        for pair in (ranges if all(isinstance(r, list) for r in ranges) else [ranges]) if ranges else []:
            if not (isinstance(pair, list) and len(pair) == 2 and all(
                    isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v) for v in pair)
                    and pair[0] < pair[1]):
                raise ConfigError(f"{where}: key 'solver.game.grid_range' must be [lo, hi] with lo < hi "
                                  f"(or one such pair per θ component), got {self.grid_range}")
        check_penalties(self, where, "solver.game")

    @property
    def learners_structure(self) -> str:
        """The information structure of the learners' policy family (``learners_information``,
        unset: ``information``)."""
        return self.information if self.learners_information is None else self.learners_information

    @property
    def mismatched(self) -> bool:
        """Whether the learners assume another information structure than the one played."""
        return self.learners_structure != self.information

    def for_learners(self) -> GameOptions:
        """These options with the learners' information structure played (their family's solves)."""
        return replace(self, information=self.learners_structure, learners_information=None)


def check_penalties(options: ALSettings, where: str, block: str) -> None:
    """A ConfigError naming the keys when ``penalty_max`` < ``initial_penalty``."""
    if options.penalty_max < options.initial_penalty:
        raise ConfigError(f"{where}: keys '{block}.initial_penalty' and '{block}.penalty_max': "
                          f"the penalty starts at {options.initial_penalty:g} above its maximum "
                          f"{options.penalty_max:g}")


def check_constrained_structures(options, problem: ILQProblem, where: str) -> None:
    """A ConfigError naming the key when a game with hard constraints is to be solved (or
    assumed by the learners) for an open-loop Nash equilibrium: the augmented-Lagrangian
    iLQGames solves for a feedback one only."""
    for key, value in (("information", getattr(options, "information", "feedback")),
                       ("learners_information", getattr(options, "learners_information", None))):
        if problem.constraints and value == "open_loop":
            raise ConfigError(f"{where}: key 'solver.game.{key}': the game {problem.name} has hard "
                              "constraints, which are solved for a feedback Nash equilibrium only "
                              "(the augmented-Lagrangian iLQGames); open loop under hard "
                              "constraints is not implemented")


#: Game problems kept per (scenario structure, horizon, compile flags) in this process: a scenario
#: of a structure seen before (sharing its symbols, :func:`~.model.scenario.load_scenario`) gets
#: that problem at its own constants (its fingerprint not computed again).
SHARED_PROBLEMS = 8
_problems = RecentCache(SHARED_PROBLEMS)


def game_problem(scenario: Scenario, horizon: int | None = None, jit: bool | None = None,
                 fast_math: bool = False) -> ILQProblem:
    """The N-player problem over x̃ = (x, θ) with θ⁺ = θ and the players' declared costs, the
    scenario's constants its constants κ (``jit``: compiled Functions, default
    ``$INTENTDEMO_JIT``; ``fast_math``: with FMA); built once per scenario structure
    (:data:`SHARED_PROBLEMS`)."""
    jit = jit_default() if jit is None else jit
    key = (scenario.structure, horizon or scenario.horizon, jit, fast_math)
    symbols, problem = _problems.get(key, (None, None))
    if symbols is scenario.x:
        return problem.with_constant_values(scenario.constant_values)
    problem = _game_problem(scenario, horizon, jit, fast_math)
    _problems.put(key, (scenario.x, problem))
    return problem


def _game_problem(scenario: Scenario, horizon: int | None, jit, fast_math: bool) -> ILQProblem:
    xt = ca.vertcat(scenario.x, scenario.theta)
    return ILQProblem(
        x=xt, u=scenario.u, p=ca.SX(0, 1), x_next=ca.vertcat(scenario.x_next, scenario.theta),
        stage_costs=[p.stage_cost for p in scenario.players],
        terminal_costs=[p.terminal_cost for p in scenario.players],
        control_sizes=scenario.control_sizes, horizon=horizon or scenario.horizon,
        name=f"{scenario.name}_game", jit=jit, fast_math=fast_math,
        constants=scenario.constants, constant_values=scenario.constant_values,
        constraints=tuple(scenario.constraints))


@dataclass
class GameSolution:
    """The players' equilibrium laws over x̃ = (x, θ) (FNE, or the OLNE's feedback realisation:
    ``result.information``) and the equilibrium trajectory at θ̄."""

    policy: AffinePolicy  #: joint control u = (u¹, …, uᴺ) as a function of x̃ (θ-columns −K)
    theta: np.ndarray     #: the nominal θ̄ the game was solved at
    result: ILQGamesResult  #: the iLQGames solve (a ConstrainedGameResult with hard constraints)
    #: K = ∂u/∂θ at (x̄, θ̄), its method and fixed-point residual (None: not converged)
    gain: ThetaGain | None
    problem: ILQProblem | None = None   #: the game solved (over x̃, with its constraints)
    check: EquilibriumCheck | None = None  #: the Nash check of its laws (solve_verified_game)
    #: how it was found: starts, escapes, alternatives (:class:`.verified.EquilibriumSearch`)
    search: object = None

    def player_policy(self, scenario: Scenario, player: int) -> AffinePolicy:
        """Player ``player``'s feedback law πⁱ_t(x̃): its rows of the joint policy."""
        return self.policy.rows(scenario.control_slices()[player])

    def theta_gain(self, scenario: Scenario, player: int) -> np.ndarray:
        """∂πⁱ_t/∂θ at (x̄_t, θ̄) by the solve's method (lq: −Pⁱ_t[:, θ]), shape (T, mᵢ, d)."""
        return -self.player_policy(scenario, player).P[:, :, scenario.n:]


def solve_game(scenario: Scenario, theta=None, x0=None, options: ILQGamesOptions | None = None,
               problem: ILQProblem | None = None, *, theta_gain_method: str | None = None,
               init=None) -> GameSolution:
    """Solve the complete-information game at θ̄ (default θ*) from x₀ (default the scenario's)
    for the equilibrium of ``options.information`` (default feedback), optionally warm-started
    from ``init`` (controls or a result, see ``solve_ilqgames``; a constrained result also
    starts the multipliers and penalties); the θ-gain by ``theta_gain_method`` (default
    ``options.theta_gain``, else ``lq``). With hard constraints the augmented-Lagrangian
    iLQGames solves it (module docstring; feedback only)."""
    theta = scenario.theta_true if theta is None else np.asarray(theta, float).ravel()
    x0 = scenario.x0 if x0 is None else np.asarray(x0, float).ravel()
    options = options or GameOptions()
    method = theta_gain_method or getattr(options, "theta_gain", "lq")
    if method not in THETA_GAINS:
        raise ConfigError(f"solve_game: unknown theta_gain '{method}' (use {', '.join(THETA_GAINS)})")
    problem = problem or game_problem(scenario)
    result = solve_profile(problem, np.concatenate([x0, theta]), options, init, "solve_game")
    return game_solution(scenario, problem, result, method, options)


def solve_profile(problem: ILQProblem, x0: np.ndarray, options, init=None,
                  where: str = "solve_game") -> ILQGamesResult:
    """One solve of the game ``problem`` from x̃₀: iLQGames in ``options.information`` (default
    feedback), or with hard constraints the augmented-Lagrangian iLQGames (feedback only;
    ``init``: controls or a result; a constrained result also starts the multipliers and
    penalties)."""
    if not problem.constraints:
        return solve_ilqgames(problem, x0, init=init, options=options,
                              information=getattr(options, "information", "feedback"))
    check_constrained_structures(options, problem, where)
    if not isinstance(options, ALSettings):
        options = ConstrainedGameOptions(**{f.name: getattr(options, f.name)
                                            for f in fields(ILQGamesOptions)})
    start = (init.multipliers, init.penalties) if isinstance(init, ConstrainedGameResult) \
        else (None, None)
    return solve_constrained_ilqgames(problem, x0, init=init, options=options,
                                      multipliers=start[0], penalties=start[1])


def game_solution(scenario: Scenario, problem: ILQProblem, result: ILQGamesResult, method: str,
                  options=None) -> GameSolution:
    """The equilibrium ``result`` of ``problem`` with its θ-gain K by ``method``: the policy's
    θ-columns −K."""
    gain = theta_gain(problem, result, scenario.n, method, options)
    P = result.policy.P.copy()
    P[:, :, scenario.n:] = -gain.K
    return GameSolution(replace(result.policy, P=P), result.X[0, scenario.n:].copy(), result, gain,
                        problem)
