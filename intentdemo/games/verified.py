"""The experiment's game at θ*: an equilibrium that holds, and which one.

iLQGames stops at a fixed point of its iteration, and a fixed point need not be a local feedback
Nash equilibrium: a player's own-control Hessian Rᵢᵢ + BᵢᵀZᵢBᵢ may be indefinite there (a saddle
of its cost-to-go: platooning's collision penalty is not convex) and the player lowers its cost
by deviating alone. :func:`solve_verified_game` checks every profile it finds
(:func:`check_profile`: feedback or open-loop Nash, as the game is solved) and

1. **escapes** where the check fails: the failing player's best response to its local optimum
   (:func:`~intentdemo.solvers.nash_check.best_response`: from both sides of its direction of
   negative curvature, to convergence; the one that gains most if several players fail), iLQGames
   restarted from the joint controls along it (the others' laws, or sequences in open loop,
   fixed) and checked again, at most ``solver.game.escape_attempts`` times. It stops early, with
   the reason recorded, when the best
   response gains nothing, breaks down or is unbounded below (no local optimum to go to), when the
   restart does not converge or breaks down, or when it returns to the profile it left (iLQGames
   is deterministic: it would do so again);
2. solves from **several starts** (``solver.game.starts``), each checked and escaped: zero
   controls, the equilibrium of the game at ``solver.game.warm_start_theta`` (solved from zero
   controls: continuation from a neighbouring θ̄), then perturbed ones (the first start's
   equilibrium controls plus N(0, (s·RMS)²) per control component, s = ``perturbation_scale``,
   seeded by ``perturbation_seed`` and the start's number). Verified profiles within
   ``DISTINCT_TOLERANCE`` of each other are one equilibrium; one of the distinct equilibria is
   chosen by ``solver.game.selection`` (:data:`SELECTION_RULES`).

With one start whose check passes this is one solve and one check, as a run did before. When no
start ends at a verified equilibrium, the best profile found (fewest failing players, then the
smallest largest unilateral gain) is returned with its failing check; when no start converges,
the first start's last iterate (no θ-gain). A start that breaks down (a SolverError: a non-finite
rollout, singular gains) counts as tried; if every start breaks down, a SolverError names them
(the solver's own, for a single start). A game with hard constraints is solved once by the
augmented-Lagrangian iLQGames and not checked here: its check is the constrained best responses
(:func:`~intentdemo.experiment.verify.constrained_nash`), which have no second-order test to
escape by.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from ..io.errors import ConfigError, SolverError
from ..model.scenario import Scenario
from ..solvers.ilqgames import ILQGamesResult
from ..solvers.nash_check import BestResponse, EquilibriumCheck, best_response, verify_equilibrium
from ..solvers.open_loop_check import committed_sequences, verify_open_loop_equilibrium
from ..solvers.policy import AffinePolicy
from ..solvers.problem import ILQProblem
from .equilibrium import SELECTIONS, GameOptions, GameSolution, game_solution, solve_profile

#: two profiles are one equilibrium when their state trajectories (x̃ = (x, θ), L∞ over all knots)
#: differ by less than this × max(1, max|x̄|); iLQGames stops when a full step moves no state by
#: more than its tolerance (10⁻⁶), so a fixed point is found to about that
DISTINCT_TOLERANCE = 1e-4


@dataclass
class Escape:
    """One escape from a profile that failed the check: whose best response, and where the
    restart from it ended."""

    attempt: int
    player: int
    best_response: BestResponse
    costs_before: np.ndarray          #: every player's cost at the profile left
    costs_after: np.ndarray | None    #: every player's cost at the restart's profile (None: none)
    outcome: str                      #: what happened, in words
    verified: bool = False            #: the restart's profile passed the check

    def to_dict(self, names: list[str]) -> dict:
        br = self.best_response
        return {"attempt": self.attempt, "player": names[self.player],
                "equilibrium_cost": br.equilibrium_cost, "best_response_cost": br.cost,
                "relative_gain": br.relative_gain, "best_response_start": br.start,
                "best_response": br.reason,
                "costs_before": dict(zip(names, map(float, self.costs_before))),
                "costs_after": None if self.costs_after is None else
                dict(zip(names, map(float, self.costs_after))),
                "outcome": self.outcome, "verified": self.verified}


@dataclass
class StartOutcome:
    """Where one start ended: its final (or best) profile, its check and the escapes taken."""

    name: str
    result: ILQGamesResult | None = None   #: None: the start broke down (``error``)
    check: EquilibriumCheck | None = None  #: None: not converged, nothing to check
    escapes: list[Escape] = field(default_factory=list)
    error: str = ""
    solution: GameSolution | None = None   #: the profile's laws with their θ-gain (converged)

    @property
    def converged(self) -> bool:
        return self.result is not None and solved(self.result)

    @property
    def verified(self) -> bool:
        return self.check is not None and not self.check.deviators()

    def to_dict(self, names: list[str]) -> dict:
        r = self.result
        return {"start": self.name, "converged": self.converged, "verified": self.verified,
                "reason": self.error or r.reason,
                "costs": None if r is None else dict(zip(names, map(float, r.cost))),
                "escapes": [e.to_dict(names) for e in self.escapes]}


@dataclass
class EquilibriumSearch:
    """Every start's outcome, the distinct verified equilibria and the one chosen."""

    starts: list[StartOutcome]
    equilibria: list[list[int]]   #: per distinct verified equilibrium, the starts that found it
    distances: np.ndarray         #: (E, E) L∞ distance between their state trajectories
    rule: str                     #: ``solver.game.selection``
    chosen: int                   #: the start whose profile the solution is
    check_time_s: float = 0.0     #: spent in the Nash checks (the rest: solves)

    @property
    def escapes(self) -> list[Escape]:
        """The escapes of the chosen start (how the returned profile was reached)."""
        return self.starts[self.chosen].escapes

    def to_dict(self, names: list[str]) -> dict:
        """results.json's ``solver.game.equilibria`` (docs/results.md)."""
        chosen = next((e for e, ks in enumerate(self.equilibria) if self.chosen in ks), None)
        return {"rule": self.rule, "chosen": chosen, "chosen_start": self.starts[self.chosen].name,
                "found": [{"starts": [self.starts[k].name for k in ks],
                           "costs": dict(zip(names, map(float, self.starts[ks[0]].result.cost)))}
                          for ks in self.equilibria],
                "distances": self.distances.tolist(),
                "starts": [s.to_dict(names) for s in self.starts]}


def solved(result: ILQGamesResult) -> bool:
    """Whether a solve ended at a profile to play: converged, or (hard constraints) at an
    augmented-Lagrangian equilibrium that stays infeasible (its violations are the run's errors)."""
    return result.converged or result.status == "infeasible"


def check_profile(problem: ILQProblem, policy: AffinePolicy,
                  result: ILQGamesResult) -> EquilibriumCheck:
    """The second-order Nash test of a profile in its information structure: feedback, against
    the others' laws ``policy`` (:func:`~intentdemo.solvers.nash_check.verify_equilibrium`);
    open loop, against the others' sequences
    (:func:`~intentdemo.solvers.open_loop_check.verify_open_loop_equilibrium`)."""
    X, U = result.X, result.U
    if result.information == "open_loop":
        return verify_open_loop_equilibrium(problem, X[0], X, U)
    return verify_equilibrium(problem, policy, X[0], X, U)


def others_play(policy: AffinePolicy, result: ILQGamesResult) -> AffinePolicy:
    """What a player's best response plays against: the others' feedback laws, or in open loop
    their control sequences (u = ū, P = 0)."""
    return committed_sequences(result.X, result.U) if result.information == "open_loop" else policy


def distance(a: np.ndarray, b: np.ndarray) -> float:
    """L∞ distance of two state trajectories."""
    return float(np.max(np.abs(a - b)))


def same_profile(a: ILQGamesResult, b: ILQGamesResult) -> bool:
    """Whether two profiles are one equilibrium (:data:`DISTINCT_TOLERANCE`)."""
    scale = max(1.0, float(np.max(np.abs(a.X))))
    return distance(a.X, b.X) < DISTINCT_TOLERANCE * scale


def badness(check: EquilibriumCheck) -> tuple[int, float]:
    """How far a profile is from passing the check: failing players, then the largest gain."""
    return len(check.deviators()), max(g.relative_gain for g in check.gains)


class _Search:
    """One game's search: the scenario, problem, x̃₀, options, and the time spent in checks."""

    def __init__(self, scenario: Scenario, problem: ILQProblem, x0: np.ndarray,
                 options: GameOptions):
        self.scenario, self.problem, self.x0, self.options = scenario, problem, x0, options
        self.check_time_s = 0.0

    def verified(self, result: ILQGamesResult) -> tuple[GameSolution, EquilibriumCheck | None]:
        """The solved ``result``'s solution (its θ-gain in the laws) and the check of those laws:
        the policy the run plays is the one checked (None under hard constraints: their check is
        the constrained best responses, :func:`~intentdemo.experiment.verify.constrained_nash`)."""
        game = game_solution(self.scenario, self.problem, result, self.options.theta_gain,
                             self.options)
        if self.problem.constraints:
            return game, None
        t0 = time.perf_counter()
        check = check_profile(self.problem, game.policy, result)
        self.check_time_s += time.perf_counter() - t0
        return game, check

    def start(self, name: str, init) -> StartOutcome:
        """Solve from ``init``, check, and escape while the check fails."""
        try:
            result = solve_profile(self.problem, self.x0, self.options, init)
        except SolverError as exc:
            return StartOutcome(name, error=str(exc))
        if not solved(result):
            return StartOutcome(name, result)
        game, check = self.verified(result)
        if check is None:
            return StartOutcome(name, result, solution=game)
        escapes, best = [], (game, check)
        for attempt in range(1, self.options.escape_attempts + 1):
            if not check.deviators():
                break
            escape, restart = self.escape(attempt, game, check)
            escapes.append(escape)
            if restart is None:
                break
            game, check = restart
            if badness(check) < badness(best[1]):
                best = restart
        game, check = (game, check) if not check.deviators() else best
        return StartOutcome(name, game.result, check, escapes, solution=game)

    def escape(self, attempt: int, game: GameSolution, check: EquilibriumCheck):
        """(the :class:`Escape`, the restart's (solution, check) or None where it ends)."""
        p, x0, result = self.problem, self.x0, game.result
        others = others_play(game.policy, result)
        responses = [best_response(p, others, x0, i, check.directions.get(i))
                     for i in check.deviators()]
        br = max(responses, key=lambda r: (r.U is not None and r.bounded, r.relative_gain))
        i, before = br.player, result.cost

        def ended(outcome, after=None, verified=False):
            return Escape(attempt, i, br, before, after, outcome, verified)

        if br.U is None:
            return ended("no restart: the best response lowers no cost"), None
        if not br.bounded:
            return ended("no restart: the best response is unbounded below (no local optimum to "
                         "go to)"), None
        try:
            restart = solve_profile(p, x0, self.options, br.U)
        except SolverError as exc:
            return ended(f"the restart from the best response broke down: {exc}"), None
        if not restart.converged:
            return ended(f"the restart from the best response did not converge "
                         f"({restart.reason})", restart.cost), None
        if same_profile(restart, result):
            return ended("the restart from the best response returned to the profile it left",
                         restart.cost), None
        new = self.verified(restart)
        failing = new[1].deviators()
        outcome = ("the restart converged to a verified local Nash equilibrium" if not failing else
                   f"the restart converged to a profile that again fails the check (players "
                   f"{', '.join(str(j + 1) for j in failing)})")
        return ended(outcome, restart.cost, not failing), new


def lowest_total_cost(outcomes: list[StartOutcome], candidates: list[int], warm, n: int) -> int:
    return min(candidates, key=lambda k: float(np.sum(outcomes[k].result.cost)))


def first(outcomes: list[StartOutcome], candidates: list[int], warm, n: int) -> int:
    return candidates[0]


def closest_to_warm_start(outcomes: list[StartOutcome], candidates: list[int], warm, n: int) -> int:
    return min(candidates, key=lambda k: distance(outcomes[k].result.X[:, :n], warm.X[:, :n]))


#: ``solver.game.selection``: (outcomes, the representative starts of the distinct verified
#: equilibria in start order, the warm start's solution or None, n) → the chosen start
SELECTION_RULES = {"lowest_total_cost": lowest_total_cost, "first": first,
                   "closest_to_warm_start": closest_to_warm_start}
assert tuple(SELECTION_RULES) == SELECTIONS


def perturbed(U: np.ndarray, scale: float, seed: int, k: int) -> np.ndarray:
    """U + N(0, (scale·RMS_c)²) per control component c (scale itself where U_c is zero)."""
    rms = np.sqrt(np.mean(U ** 2, axis=0))
    sigma = scale * np.where(rms > 0, rms, 1.0)
    return U + np.random.default_rng([seed, k]).standard_normal(U.shape) * sigma


def solve_verified_game(scenario: Scenario, theta: np.ndarray, options: GameOptions,
                        problem: ILQProblem, where: str = "config") -> GameSolution:
    """The game at θ̄ from the scenario's x₀ by the search of the module docstring; the θ-gain by
    ``options.theta_gain`` at the chosen profile. ``solved(result)`` False: no start converged
    (the solution then has no θ-gain); ``check.deviators()`` not empty: none is verified; with
    hard constraints one start, no check (``check`` None) and no escape."""
    theta = np.asarray(theta, float).ravel()
    if problem.constraints and options.starts > 1:
        raise ConfigError(f"{where}: key 'solver.game.starts': several starts are told apart by "
                          "the second-order Nash check, which a game with hard constraints does "
                          "not have (use starts: 1)")
    if options.warm_start_theta and len(options.warm_start_theta) != scenario.d:
        raise ConfigError(f"{where}: key 'solver.game.warm_start_theta' has "
                          f"{len(options.warm_start_theta)} entries, the scenario's θ has {scenario.d}")
    search = _Search(scenario, problem, np.concatenate([scenario.x0, theta]), options)
    T, m = problem.horizon, problem.m
    outcomes, warm = [search.start("zero controls", None)], None
    if options.warm_start_theta:
        name = f"warm start (the equilibrium at θ̄ = {list(options.warm_start_theta)})"
        try:
            warm = solve_profile(problem, np.concatenate([scenario.x0, options.warm_start_theta]),
                                 options)
        except SolverError as exc:
            outcomes.append(StartOutcome(name, error=f"the warm-start game broke down: {exc}"))
        else:
            outcomes.append(search.start(name, warm.U) if warm.converged else StartOutcome(
                name, error=f"the warm-start game did not converge ({warm.reason})"))
    base = outcomes[0].result.U if outcomes[0].converged else np.zeros((T, m))
    for k in range(len(outcomes), options.starts):
        outcomes.append(search.start(f"perturbed {k}", perturbed(
            base, options.perturbation_scale, options.perturbation_seed, k)))
    finished = [k for k, o in enumerate(outcomes) if o.result is not None]
    if not finished and len(outcomes) == 1:
        raise SolverError(outcomes[0].error)      # (as a single solve raises it)
    if not finished:
        raise SolverError(f"{where}: the complete-information game broke down from every start: "
                          + "; ".join(f"{o.name}: {o.error}" for o in outcomes))
    equilibria = []
    for k, o in enumerate(outcomes):
        if o.verified:
            same = next((e for e in equilibria if same_profile(outcomes[e[0]].result, o.result)), None)
            (same.append(k) if same is not None else equilibria.append([k]))
    reps = [e[0] for e in equilibria]
    distances = np.array([[distance(outcomes[a].result.X, outcomes[b].result.X) for b in reps]
                          for a in reps]).reshape(len(reps), len(reps))
    if reps:
        chosen = SELECTION_RULES[options.selection](outcomes, reps, warm, scenario.n)
    else:
        checked = [k for k in finished if outcomes[k].check is not None]
        chosen = min(checked, key=lambda k: badness(outcomes[k].check)) if checked else finished[0]
    found = EquilibriumSearch(outcomes, equilibria, distances, options.selection, chosen,
                              search.check_time_s)
    o = outcomes[chosen]
    if not o.converged:
        return GameSolution(o.result.policy, theta, o.result, None, problem, search=found)
    return replace(o.solution, check=o.check, search=found)
