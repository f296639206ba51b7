"""Self-verification of a run: every claim of a result checked and reported as diagnostics.

Each check returns :class:`Diagnostic` entries (``level`` info | warning | error, a ``code``, a
message naming the model, player and step t where it applies, and the number it is about):

============================  =======  ==========================================================
code                          level    check
============================  =======  ==========================================================
``nonconvex_cost``            error    a player's stage cost has a negative eigenvalue of its Hessian
                                       in the player's own controls on the nominal (the zero-control
                                       rollout from x₀ at θ̄), checked before the game solve; the
                                       message names the scenario parameters it depends on
``not_local_nash``            error    the game solution fails the second-order feedback-Nash test:
                                       a player's own-control Hessian Rᵢᵢ + BᵢᵀZᵢBᵢ of its LQ
                                       subproblem is not positive definite at some step, or the
                                       player lowers its cost by more than ``NASH_TOLERANCE``
                                       (relative) by re-optimising alone (:mod:`~intentdemo.solvers.nash_check`)
``local_nash``                info     the same numbers when the test passes
``nash_escape``               info     an escape from a profile that failed the test (the player,
                                       its best response's gain, where iLQGames restarted from it
                                       ended: :mod:`~intentdemo.games.verified`)
``equilibria``                info     with ``solver.game.starts`` > 1: the distinct verified
                                       equilibria found, their costs and distances, the one chosen
``not_converged``             error    the game at θ* did not converge from any start (iterations,
                                       last step, residual): no closed loops are run
``singular_cost``             info     a player's stage-cost Hessian in its own controls is singular
                                       at every step of that rollout: only its terminal cost (through
                                       the dynamics) can make its subproblem definite; named by the
                                       error if the game's Riccati recursion then breaks down
``demonstration_not_minimum`` error    player 1's solution of its demonstration problem is no strict
                                       minimum: the Hessian R + BᵀZB of its cost-to-go in u¹ under the
                                       teaching law is singular (a direction of u¹ costs nothing, e.g.
                                       with ρ1 = 0) or indefinite at some step
``demonstration_minimum``     info     the smallest eigenvalue of that Hessian when it is definite
``constraint_violation``      error    a hard constraint (``sc.constraint``) is violated by more than
                                       ``solver.game.constraint_tolerance``: by the game equilibrium,
                                       player 1's demonstration plan or an executed closed loop
                                       (constraint, step and component named)
``active_constraints``        info     the hard constraints active at the equilibrium (steps)
``not_local_open_loop_nash``  error    an open-loop Nash equilibrium (``solver.game.information:
                                       open_loop``) fails its test: a player's Hessian of its cost
                                       in its own control sequence (the others' sequences fixed)
                                       is not positive definite (a pivot Rᵢᵢ + BᵢᵀVᵢBᵢ of its own
                                       LQ problem), or the player lowers its cost by more than
                                       ``NASH_TOLERANCE`` by changing its own sequence alone
                                       (:mod:`~intentdemo.solvers.open_loop_check`)
``local_open_loop_nash``      info     the same numbers when the open-loop test passes
``check_not_converged``       warning  a solver inside a check (a best response) did not converge
``bound_violation``           warning  an executed closed loop leaves a declared control bound or
                                       path constraint by more than ``BOUND_TOLERANCE``
``estimator_unstable``        warning  an estimator's per-step contraction factor of the estimate
                                       error exceeds 1 at some steps
``estimator_contraction``     info     the largest factor when it does not
``diverging``                 error    an estimate error or state exceeds ``DIVERGENCE_FACTOR`` ×
                                       its reference scale (a cost: the factor squared)
``non_finite``                error    a stage cost is not finite (model and step named)
``no_uncertain_player``       info     no player is uncertain: the three models coincide
============================  =======  ==========================================================

The contraction factor of uncertain player j at step t is that of the estimate-error map
θ̂⁺ − θ* = J_t (θ̂ − θ*), J_t = ∂mean(b⁺)/∂mean(b) at the executed (x_t, u¹_t) (:func:`error_maps`):
for the gradient MLE J_t = I − 2αK_tᵀK_t with K_t = ∂π¹_t/∂θ (Proposition 1's quantity) and the
factor is σ_max(J_t); for the Gaussian belief J_t = Σ_{t+1}Σ_t⁻¹, whose factor is its spectral
radius (it contracts in the Σ⁻¹-norm); with another policy family or estimator, the Jacobian. A factor of exactly 1 (an unobservable direction, K_t = 0) is
counted but is no warning. Any error makes a result invalid: ``valid`` is false in results.json
and the CLI exits with 1.

Under hard constraints the Nash test is :func:`constrained_nash`: each player's *local*
constrained best response (:func:`~intentdemo.solvers.nash_check.constrained_gains`: the
augmented-Lagrangian iLQR over its own controls, the others' feedback laws fixed, every constraint
it is subject to enforced, started at its equilibrium controls, multipliers and penalties) must
not lower its cost by more than ``CONSTRAINED_NASH_TOLERANCE`` (relative). It is a local test:
from zero multipliers a best response can leave for another local minimum (docs/constraints.md).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import casadi as ca
import numpy as np

from ..games.verified import check_profile, solved
from ..io.errors import SolverError
from ..model.interaction import MODELS
from ..model.scenario import Scenario, load_scenario
from ..solvers.augmented_lagrangian import ConstrainedILQROptions
from ..solvers.compiled import Evaluator, contiguous
from ..solvers.constraints import ConstraintReport, report
from ..solvers.nash_check import (CURVATURE_TOLERANCE, NASH_TOLERANCE, constrained_gains,
                                   policy_evaluation)

LEVELS = ("info", "warning", "error")
#: the largest relative gain under hard constraints: the equilibrium meets them to
#: constraint_tolerance only, and a best response may use that slack (a gain of about
#: λ·tolerance); the issue's 1e-3 (NASH_TOLERANCE, without constraints: solvers.nash_check)
CONSTRAINED_NASH_TOLERANCE = 1e-3
CONVEXITY_TOLERANCE = 1e-9   #: convex: λ_min ≥ −this × max(1, max|H|)
BOUND_TOLERANCE = 1e-6       #: absolute tolerance of control bounds and path constraints
CONTRACTION_TOLERANCE = 1e-9  #: a factor above 1 + this is expanding
DIVERGENCE_FACTOR = 100.0    #: multiple of the reference scale beyond which a run diverges (a
#: per-step error factor of 1.1 over 50 steps already exceeds it; the shipped configs stay below 2.3)


@dataclass
class Diagnostic:
    level: str                 #: info | warning | error
    code: str
    message: str
    model: str | None = None
    player: str | None = None
    t: int | None = None
    value: float | None = None

    def to_dict(self) -> dict:
        d = asdict(self)
        if d["value"] is not None:
            d["value"] = float(d["value"])
        return d


def valid(diagnostics: list[Diagnostic]) -> bool:
    """No error among the diagnostics."""
    return not any(d.level == "error" for d in diagnostics)


def by_level(diagnostics: list[Diagnostic], level: str) -> list[Diagnostic]:
    return [d for d in diagnostics if d.level == level]


def report_lines(diagnostics: list[Diagnostic], level: str) -> list[str]:
    """One printable line per diagnostic of ``level``."""
    return [f"{level}: [{d.code}] {d.message}" for d in by_level(diagnostics, level)]


# -- cost convexity (before the game solve) --------------------------------------------------------
def cost_convexity(scenario: Scenario, game_problem, theta: np.ndarray,
                   where: str = "") -> list[Diagnostic]:
    """Each player's stage-cost Hessian in its own controls along the zero-control rollout of the
    game problem from (x₀, θ̄): a negative eigenvalue is ``nonconvex_cost`` (an error, naming
    the scenario parameters it depends on, keys of config ``where``); one singular at every
    step is ``singular_cost`` (an info)."""
    T = game_problem.horizon
    zero, U = game_problem.zero_parameters(), np.zeros((T, game_problem.m))
    X = np.empty((T + 1, game_problem.n))
    X[0] = np.concatenate([scenario.x0, theta])
    f = game_problem.dynamics          # step by step: the compiled rollout is the game solve's
    f = ca.Function(f.name(), f.sx_in(), [ca.densify(e) for e in f.call(f.sx_in())])
    x, x_next = X[0].copy(), np.empty(game_problem.n)
    step = Evaluator(f).bind([x, U[0], contiguous(zero[0])], [x_next])   # in place, no DM
    for t in range(T):
        step()
        X[t + 1] = x[:] = x_next
    if not np.all(np.isfinite(X)):
        return []          # the game solve reports a non-finite rollout itself
    R = game_problem.lq_approximation(X, U, zero)["R"]
    out = []
    for i, (p, sl) in enumerate(zip(scenario.players, scenario.control_slices())):
        H = R[:, i, sl, sl]
        lam = np.linalg.eigvalsh(H).min(axis=1)
        t = int(np.argmin(lam))
        scale = CONVEXITY_TOLERANCE * max(1.0, np.max(np.abs(H)))
        if lam[t] < -scale:
            names = _parameters_of(scenario, i, X[t, :scenario.n], U[t], theta, H[t])
            out.append(Diagnostic(
                "error", "nonconvex_cost",
                f"player '{p.name}''s stage cost is not convex in its own controls "
                f"({', '.join(p.control_names)}): the smallest eigenvalue of its Hessian is "
                f"{lam[t]:.4g} at t = {t} of the zero-control rollout"
                + (f"; it depends on the scenario parameters {names}"
                   + (f" (keys 'parameters.<name>' of {where})" if where else "") if names else ""),
                player=p.name, t=t, value=float(lam[t])))
        elif np.all(lam <= scale):
            out.append(Diagnostic(
                "info", "singular_cost",
                f"player '{p.name}''s stage cost has a singular Hessian in its own controls "
                f"({', '.join(p.control_names)}) at every step of the zero-control rollout (smallest "
                f"eigenvalue ≤ {lam.max():.3g}): only its terminal cost, through the dynamics, can "
                "make its subproblem positive definite", player=p.name,
                value=float(lam.max())))
    return out


def game_failure(exc: Exception, diagnostics: list[Diagnostic], where: str) -> Exception:
    """The game solve's SolverError ``exc`` with the config ``where`` and, when the Riccati
    recursion broke down, the players whose stage cost is singular in their own controls
    (``singular_cost``), the likely cause."""
    singular = [d for d in diagnostics if d.code == "singular_cost"]
    hint = ("; the likely cause: " + "; ".join(d.message for d in singular)
            + " — give its controls a stage cost (e.g. + w·‖u‖²)"
            if singular and "non-finite gains" in str(exc) else "")
    return type(exc)(f"{where}: {exc}{hint}")


def _parameters_of(scenario: Scenario, i: int, x, u, theta, H) -> str:
    """The scalar scenario parameters that player i's own-control Hessian depends on, the
    negative ones first and marked (:func:`_dependent_parameters`)."""
    def hessian(other):
        return np.asarray(ca.Function("h", [other.x, other.u, other.theta], [ca.hessian(
            other.fix_constants(other.players[i].stage_cost), other.players[i].u)[0]])(x, u, theta))
    found = sorted(_dependent_parameters(scenario, hessian, H), key=lambda kv: kv[1] >= 0)
    return ", ".join(f"'{key}' = {value:g}" + (" (negative)" if value < 0 else "") for key, value in found)


def _dependent_parameters(scenario: Scenario, probe, reference) -> list[tuple[str, float]]:
    """(key, value) of the scalar scenario parameters whose change (+1, each in turn) changes
    ``probe(scenario)`` from ``reference``. The scenario is rebuilt for each, so this runs only
    when a check has failed; a parameter that cannot be perturbed is skipped."""
    if not scenario.source:
        return []
    found = []
    for key, value in scenario.parameters.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or key in ("horizon",):
            continue
        try:
            other = load_scenario(scenario.source, dict(scenario.parameters, **{key: value + 1.0}))
        except Exception:  # noqa: BLE001 — a parameter that cannot be perturbed is skipped
            continue
        if not np.allclose(probe(other), reference):
            found.append((key, value))
    return found


def _estimator_source(scenario: Scenario, system, name: str) -> str:
    """Which config key sets uncertain player ``name``'s estimator: 'learners.<name>' when the
    simulated learner's parameters differ from the scenario's, else the scenario parameters its
    parameters depend on."""
    j = scenario.player_index(name)
    m1 = scenario.control_sizes[0]

    def values(sc):
        return np.concatenate([np.ravel(v) for v in sc.players[j].estimator.parameter_values(m1).values()])
    own, simulated = scenario.players[j].estimator, system.scenario.players[j].estimator
    text = ", ".join(f"{k} = {np.ravel(v)[0]:g}" if np.size(v) == 1 else k
                     for k, v in simulated.parameter_values(m1).items())
    if system.scenario is not scenario and not np.allclose(values(system.scenario), values(scenario)):
        return f"its estimator ({own.kind}: {text}) is set by key 'learners.{name}'"
    keys = [k for k, _ in _dependent_parameters(scenario, values, values(scenario))]
    return f"its estimator ({own.kind}: {text})" + (
        " depends on key " + ", ".join(f"'parameters.{k}'" for k in keys) if keys else "")


# -- the Nash equilibrium --------------------------------------------------------------------------
@dataclass(frozen=True)
class NashWording:
    """What the Nash test of one information structure says (codes and message pieces)."""

    kind: str                    #: "feedback Nash", "open-loop Nash"
    failed: str                  #: the error's code
    passed: str                  #: the info's code
    hessian: str                 #: the player's second-order condition that failed, at t = {t}
    others: str                  #: what the best response plays against
    best_response: str           #: the best response's solve
    gradient: str                #: the first-order residual
    curvature: str               #: the smallest curvature reported


NASH = {
    "feedback": NashWording(
        "feedback Nash", "not_local_nash", "local_nash",
        "own-control Hessian Rᵢᵢ + BᵢᵀZᵢBᵢ of its LQ subproblem is not positive definite at t = {t}",
        "by re-optimising alone against the others' feedback laws",
        "iLQR against the others' feedback laws", "max|∂Qᵢ/∂uⁱ|", "own-control Hessian eigenvalue"),
    "open_loop": NashWording(
        "open-loop Nash", "not_local_open_loop_nash", "local_open_loop_nash",
        "Hessian of its cost in its own control sequence (the others' fixed) is not positive "
        "definite: its pivot Rᵢᵢ + BᵢᵀVᵢBᵢ at t = {t}",
        "by changing its own control sequence alone, the others' sequences fixed",
        "iLQR over its own sequence, the others' sequences fixed", "max|∂Jᵢ/∂uⁱ_t|",
        "own-sequence Hessian pivot eigenvalue"),
}


def game_convergence(game) -> list[Diagnostic]:
    """``not_converged`` (an error) when the game at θ* converged from no start."""
    res = game.result
    if solved(res):
        return []
    tried = len(game.search.starts) if game.search is not None else 1
    return [Diagnostic(
        "error", "not_converged",
        f"the complete-information game did not converge ({tried} start{'s' * (tried > 1)} "
        f"tried): {res.iterations} iterations, last step {res.step:.3g}, residual (state change "
        f"of a full step) {res.residual:.3g}; {res.reason}. No closed loop was run",
        value=float(res.residual))]


def equilibrium_search(scenario: Scenario, game) -> list[Diagnostic]:
    """``nash_escape`` for every escape (of every start) and, with several starts,
    ``equilibria``: what :func:`~intentdemo.games.verified.solve_verified_game` did."""
    found, names, out = game.search, [p.name for p in scenario.players], []
    if found is None:
        return out
    for start, e in ((s, e) for s in found.starts for e in s.escapes):
        br = e.best_response
        after = "" if e.costs_after is None else \
            " (costs " + ", ".join(f"{n} {c:.6g}" for n, c in zip(names, e.costs_after)) + ")"
        out.append(Diagnostic(
            "info", "nash_escape",
            (f"start '{start.name}', " if len(found.starts) > 1 else "")
            + f"escape {e.attempt}: player '{names[e.player]}' left a profile that is not a local "
            f"Nash equilibrium: its best response (from {br.start or 'nowhere'}) lowers its cost "
            f"from {br.equilibrium_cost:.6g} to {br.cost:.6g} (relative gain "
            f"{br.relative_gain:.3g}); {e.outcome}{after}", player=names[e.player],
            value=br.relative_gain))
    if len(found.starts) > 1:
        costs = "; ".join(f"{k + 1}: " + ", ".join(
            f"{n} {c:.6g}" for n, c in zip(names, found.starts[ks[0]].result.cost))
            + f" (starts: {', '.join(found.starts[j].name for j in ks)})"
            for k, ks in enumerate(found.equilibria))
        spread = float(found.distances.max()) if found.distances.size else 0.0
        chosen = found.starts[found.chosen].name
        out.append(Diagnostic(
            "info", "equilibria",
            f"{len(found.starts)} starts found {len(found.equilibria)} distinct verified local "
            f"Nash equilibri{'um' if len(found.equilibria) == 1 else 'a'}"
            + (f" ({costs}; largest L∞ state distance between them {spread:.3g})" if costs else "")
            + (f"; chosen by rule {found.rule}: the one of start '{chosen}'" if found.equilibria
               else ""), value=float(len(found.equilibria))))
    return out


def nash(scenario: Scenario, game_problem, game, constraint_tolerance: float = 1e-4
         ) -> list[Diagnostic]:
    """The second-order local Nash test of the game solution in its information structure
    (:data:`NASH`: feedback, :mod:`~intentdemo.solvers.nash_check`; open loop,
    :mod:`~intentdemo.solvers.open_loop_check`; one solve serves the passive and complete
    models, which play its policies; the check the solve made, :attr:`GameSolution.check`,
    when it made one): ``not_local_nash`` or ``local_nash`` (open loop:
    ``not_local_open_loop_nash`` or ``local_open_loop_nash``); with hard constraints
    :func:`constrained_nash` (feedback only)."""
    if game_problem.constraints:
        return constrained_nash(scenario, game_problem, game, constraint_tolerance)
    res = game.result
    w = NASH[res.information]
    v = game.check or check_profile(game_problem, game.policy, res)
    names = [p.name for p in scenario.players]
    tried = sum(len(s.escapes) for s in game.search.starts) if game.search is not None else 0
    after = (f" (after {tried} escape attempt{'s' * (tried > 1)} from "
             f"{len(game.search.starts)} start{'s' * (len(game.search.starts) > 1)}, none reaching "
             "a verified equilibrium: see nash_escape; the best profile found)") if tried else ""
    out = []
    for i, name in enumerate(names):
        lam, t = v.min_curvature[i], int(v.curvature_step[i])
        g = v.gains[i]
        if not v.positive_definite[i]:
            out.append(Diagnostic(
                "error", w.failed,
                f"not a local {w.kind} equilibrium: player '{name}''s {w.hessian.format(t=t)} "
                f"(smallest eigenvalue {lam:.4g}); the equilibrium conditions hold there at a "
                "saddle, not a minimum" + after, player=name, t=t, value=lam))
        if g.relative_gain > NASH_TOLERANCE:
            out.append(Diagnostic(
                "error", w.failed,
                f"not a local {w.kind} equilibrium: player '{name}' lowers its cost from "
                f"{g.equilibrium_cost:.6g} to {g.best_response_cost:.6g} (relative gain "
                f"{g.relative_gain:.3g} > {NASH_TOLERANCE:g}) {w.others}" + after, player=name,
                value=g.relative_gain))
        if not g.converged:
            out.append(Diagnostic(
                "warning", "check_not_converged",
                f"player '{name}''s best response ({w.best_response}) did not "
                f"converge ({g.reason}); its gain {g.relative_gain:.3g} is a lower bound",
                player=name, value=g.relative_gain))
    if not any(d.code == w.failed for d in out):
        i = int(np.argmin(v.min_curvature))
        out.append(Diagnostic(
            "info", w.passed,
            f"local {w.kind} equilibrium: first-order residual {w.gradient} = "
            f"{v.first_order_residual:.2e}; smallest {w.curvature} "
            f"{v.min_curvature[i]:.4g} (player '{names[i]}', t = {int(v.curvature_step[i])}); "
            f"largest unilateral gain {max(g.relative_gain for g in v.gains):.2e} (relative)",
            player=names[i], t=int(v.curvature_step[i]), value=float(v.min_curvature[i])))
    return out


def constrained_nash(scenario: Scenario, game_problem, game, tolerance: float) -> list[Diagnostic]:
    """The local constrained Nash test (module docstring), the constraints along the equilibrium
    (``constraint_violation`` above ``tolerance``) and the active ones (``active_constraints``)."""
    res, names = game.result, [p.name for p in scenario.players]
    check = constrained_gains(game_problem, game.policy, res.X[0],
                              ConstrainedILQROptions(constraint_tolerance=tolerance),
                              multipliers=res.multipliers, penalties=res.penalties)
    out = violations(scenario, check.constraints, tolerance, "the game equilibrium")
    if out and not res.converged:
        max(out, key=lambda d: d.value).message += f" (the constrained game solve: {res.reason})"
    for g in check.gains:
        name = names[g.player]
        if g.relative_gain > CONSTRAINED_NASH_TOLERANCE:
            out.append(Diagnostic(
                "error", "not_local_nash",
                f"not a local constrained feedback Nash equilibrium: player '{name}' lowers its "
                f"cost from {g.equilibrium_cost:.6g} to {g.best_response_cost:.6g} (relative gain "
                f"{g.relative_gain:.3g} > {CONSTRAINED_NASH_TOLERANCE:g}) by a feasible best "
                "response against the others' feedback laws", player=name, value=g.relative_gain))
        if not (g.converged and g.feasible):
            out.append(Diagnostic(
                "warning", "check_not_converged",
                f"player '{name}''s constrained best response (AL iLQR against the others' "
                f"feedback laws) did not converge{'' if g.feasible else ' to a feasible point'} "
                f"({g.reason}); it counts as no gain", player=name, value=g.relative_gain))
    mu = [m for by_player in res.penalties.values() for m in by_player.values()]
    if not any(d.code == "not_local_nash" for d in out):
        worst = max(check.gains, key=lambda g: g.relative_gain)
        out.append(Diagnostic(
            "info", "local_nash",
            "local constrained feedback Nash equilibrium (the augmented-Lagrangian equilibrium at "
            f"penalties μ ∈ [{min(mu):g}, {max(mu):g}]): no player's local constrained best "
            "response (AL iLQR from its equilibrium controls, multipliers and penalties, the "
            "others' feedback laws fixed, every constraint it is subject to enforced) gains more "
            f"than {worst.relative_gain:.2e} (relative, player '{names[worst.player]}'); largest "
            f"violation {check.max_violation:.2e}", player=names[worst.player],
            value=worst.relative_gain))
    active = [c for c in check.constraints if c.active_steps]
    out.append(Diagnostic(
        "info", "active_constraints",
        "active constraints at the equilibrium (g ≥ −tolerance): "
        + ("; ".join(f"'{c.name}' at {_steps(c.active_steps)}" for c in active) if active
           else "none") + f" (of {len(check.constraints)})", value=float(len(active))))
    return out


def violations(scenario: Scenario, reports: list[ConstraintReport], tolerance: float,
               what: str, model: str | None = None) -> list[Diagnostic]:
    """``constraint_violation`` errors of the constraints violated by more than ``tolerance``
    in ``reports`` (along ``what``)."""
    out, declared = [], {c.name: c for c in scenario.constraints}
    for c in reports:
        if c.max_violation > tolerance:
            players = declared[c.name].players        # (the scenario's: a report's may be z-space)
            subject = "shared" if players is None else "of " + ", ".join(
                f"'{scenario.players[i].name}'" for i in players)
            at = f"t = {c.step}" + (f", component {c.component}" if declared[c.name].size > 1
                                    else "")
            out.append(Diagnostic(
                "error", "constraint_violation",
                f"{what}: constraint '{c.name}' ({subject}) is violated by {c.max_violation:.3g} "
                f"at {at} (constraint_tolerance {tolerance:g})", model=model,
                player=None if players is None or len(players) != 1
                else scenario.players[players[0]].name, t=c.step, value=c.max_violation))
    return out


def _steps(steps: list[int]) -> str:
    """'t = 3–7, 12' for the steps [3, 4, 5, 6, 7, 12]."""
    runs, start = [], steps[0]
    for a, b in zip(steps, steps[1:] + [None]):
        if b != a + 1:
            runs.append(f"{start}" if start == a else f"{start}–{a}")
            start = b
    return "t = " + ", ".join(runs)


# -- player 1's demonstration solve ---------------------------------------------------------------
def demonstration(scenario: Scenario, problem, demo, params: np.ndarray,
                  rho1: float) -> list[Diagnostic]:
    """The second-order condition of player 1's demonstration solution ``demo`` (iLQR's, with its
    law u¹ = ū − P(z − z̄)): the Hessian R + BᵀZ_{t+1}B of the cost-to-go in u¹_t under that law
    (:func:`~intentdemo.solvers.nash_check.policy_evaluation`: Z from the law, independent of the
    solver's recursion; in iLQR's LQ model, exact for an LQ game, on furniture 0.1 % from the
    finite-difference Hessian of the cost-to-go) must be positive definite at every step in the
    controls not held at a bound (under hard constraints no check: see the code). Else
    ``demonstration_not_minimum``: singular, the teaching law
    is one of many equally good ones (a direction of u¹ moves no cost, e.g. with ρ1 = 0 the
    controls that do not move the learners' estimates), or indefinite (a saddle);
    ``demonstration_minimum`` when it holds."""
    if problem.constraints:           # the condition is then the reduced Hessian on the active
        return []                     # constraints' tangent space: not checked here
    lq = problem.lq_approximation(demo.X, demo.U, params)
    _, (H,) = policy_evaluation(lq, demo.policy.P, problem.control_sizes)
    p1 = scenario.players[0]
    bounds = scenario.control_bounds.get(p1.name)
    free = np.ones(demo.U.shape, bool) if bounds is None else \
        (demo.U > bounds.lower + BOUND_TOLERANCE) & (demo.U < bounds.upper - BOUND_TOLERANCE)
    lam, vec = np.full(len(H), np.inf), [None] * len(H)
    for t, f in enumerate(free):
        if f.any():
            w, v = np.linalg.eigh(H[t][np.ix_(f, f)])
            lam[t], vec[t] = w[0], np.zeros(len(f))
            vec[t][f] = v[:, 0]
    if not np.isfinite(lam).any():
        return []                     # every control at a bound at every step: nothing free
    t = int(np.argmin(lam))
    tol = CURVATURE_TOLERANCE * max(1.0, float(np.max(np.abs(H))))
    if lam[t] > tol:
        return [Diagnostic("info", "demonstration_minimum",
                           f"player '{p1.name}''s demonstration solution is a strict local minimum: "
                           f"smallest eigenvalue of its control Hessian R + BᵀZB {lam[t]:.4g} "
                           f"(t = {t})", player=p1.name, t=t, value=float(lam[t]))]
    direction = ", ".join(f"{n} {c:+.2g}" for c, n in zip(vec[t], p1.control_names) if abs(c) > 1e-3)
    bad = int(np.sum(lam <= tol))
    kind = ("singular: the cost-to-go has no curvature along a direction of u¹, so the teaching law "
            "is not determined there (one of many equally good ones)" if lam[t] >= -tol else
            "indefinite: the solution is a saddle point, not a minimum")
    hint = ("; with ρ1 = 0 nothing charges the controls that do not move the learners' estimates: "
            "give ρ1 > 0 (key 'rho1')" if rho1 == 0 else "")
    return [Diagnostic("error", "demonstration_not_minimum",
                       f"player '{p1.name}''s demonstration problem has no strict minimum: the Hessian "
                       f"R + BᵀZB of its cost-to-go in its controls is {kind} (smallest eigenvalue "
                       f"{lam[t]:.3g} at t = {t}, along {direction}; {bad} of {len(H)} steps)"
                       + hint, player=p1.name, t=t, value=float(lam[t]))]


# -- closed loops ----------------------------------------------------------------------------------
def hard_constraints(scenario: Scenario, game, runs: dict, tolerance: float) -> list[Diagnostic]:
    """``constraint_violation`` of every hard constraint along every executed closed loop: g on
    (x_t, u_t, θ*_t) by the game problem's maps; a g that is not finite there is named too."""
    problem = game.problem
    if problem is None or not problem.constraints:
        return []
    out = []
    for model, run in runs.items():
        X = np.hstack([run.x, run.theta_true])
        try:
            reports = report(problem.constraints, *problem.constraint_values(
                X, run.u, problem.zero_parameters()), tolerance, f"{model}")
        except SolverError as exc:
            out.append(Diagnostic("error", "constraint_violation", f"{model}: {exc}", model=model))
            continue
        out += violations(scenario, reports, tolerance, model, model)
    return out


def constraint_violations(scenario: Scenario, run) -> list[tuple[str, str, float, int]]:
    """(what, player, largest violation, first step beyond ``BOUND_TOLERANCE``) of every declared
    control bound (any player) and path constraint h(x, u; θ*_t) (player 1's, the constraint of
    its demonstration problem) along an executed run that violates it."""
    out = []
    for p, sl in zip(scenario.players, scenario.control_slices()):
        bounds = scenario.control_bounds.get(p.name)
        if bounds is None:
            continue
        u = run.u[:, sl]
        v = np.maximum(bounds.lower - u, u - bounds.upper)
        for k, name in enumerate(p.control_names):
            if v[:, k].max() > BOUND_TOLERANCE:
                out.append((f"the bound [{bounds.lower[k]:g}, {bounds.upper[k]:g}] on control "
                            f"'{p.name}_{name}'", p.name, float(v[:, k].max()),
                            int(np.argmax(v[:, k] > BOUND_TOLERANCE))))
    T = scenario.horizon
    for name, expr, lo, hi in scenario.path_constraints:
        h = ca.Function(name, [scenario.x, scenario.u, scenario.theta],
                        [scenario.fix_constants(expr)]).map(T)
        vals = np.asarray(h(run.x[:T].T, run.u.T, run.theta_true[:T].T)).ravel()
        v = np.maximum(lo - vals, vals - hi)
        if v.max() > BOUND_TOLERANCE:
            out.append((f"path constraint '{name}' ({lo:g} ≤ h ≤ {hi:g})", scenario.players[0].name,
                        float(v.max()), int(np.argmax(v > BOUND_TOLERANCE))))
    return out


def bound_violations(scenario: Scenario, runs: dict, methods: dict) -> list[Diagnostic]:
    """``bound_violation`` warnings for every run and violated bound or path constraint, with
    what would enforce it; ``methods[model]`` is player 1's teaching law in that run (a
    ``solver.demonstration_method``) or None where player 1 plays its game policy."""
    out = []
    p1 = scenario.players[0].name
    for model, run in runs.items():
        method = methods.get(model)
        for what, player, worst, t in constraint_violations(scenario, run):
            if method is not None and player == p1 and method != "nlp_receding":
                advice = ("the iLQR teaching law keeps control bounds, not path constraints: use "
                          "solver.demonstration_method: nlp_receding (or nlp)" if method == "ilqr"
                          else "the TV-LQR about the NLP plan does not keep them off the plan: use "
                          "solver.demonstration_method: nlp_receding")
            elif method is not None and player == p1:
                advice = "the receding-horizon NLP holds them only to its constraint tolerance"
            else:
                advice = ("the game policies (iLQGames) enforce no bounds or path constraints; only "
                          "player 1's demonstration can (solver.demonstration_method: nlp_receding)")
            out.append(Diagnostic("warning", "bound_violation",
                                  f"{model}: {what} is violated by up to {worst:.4g}, first at "
                                  f"t = {t} (player '{player}'): {advice}",
                                  model=model, player=player, t=t, value=worst))
    return out


def _replay_jacobians(system):
    """(z, u, p) → (z⁺, J) with J the stacked d × d Jacobians ∂mean(bʲ⁺)/∂mean(bʲ) of every
    uncertain player, mapped over the horizon (the beliefs are replayed from the executed u)."""
    z, p = system.z, system.p
    u = ca.SX.sym("u", sum(system.scenario.control_sizes))
    zn = system.observe(z, u, p)
    means, means_next = system.estimates(z)[0], system.estimates(zn)[0]
    J = [ca.mtimes(ca.jacobian(means_next[:, k], z), ca.jacobian(means[:, k], z).T)
         for k in range(len(system.uncertain))]
    step = ca.Function("belief_jacobians", [z, u, p], [zn, ca.vec(ca.horzcat(*J))])
    return step.mapaccum("replay", system.scenario.horizon)


def error_maps(system, game_policy, params: np.ndarray, run, replay=None) -> np.ndarray:
    """J_t of every uncertain player along a run, shape (T, N_uncertain, d, d). Where the learners'
    policy family is the game policy (affine in θ), in closed form: the gradient MLE's
    I − 2αK_tᵀK_t with K_t = ∂π¹_t/∂θ = −P¹_t[:, θ], the Gaussian belief's Σ_{t+1}Σ_t⁻¹ from the
    run's covariances; otherwise (a policy family of ``solver.game.expansion``, another estimator)
    the Jacobian of the belief update along the run replayed from its executed controls
    (``replay``: the Function of :func:`_replay_jacobians`, built when needed)."""
    sc, T, d, n = system.scenario, system.scenario.horizon, system.scenario.d, system.scenario.n
    J = np.empty((T, len(system.uncertain), d, d))
    generic = []
    for k, j in enumerate(system.uncertain):
        kind = sc.players[j].estimator.kind if system.family_shape is None else None
        if kind == "gradient_mle":
            K = -game_policy.P[:, sc.control_slices()[0], n:]
            J[:, k] = np.eye(d) - 2 * sc.players[j].estimator.step * K.transpose(0, 2, 1) @ K
        elif kind == "gaussian":
            J[:, k] = run.covs[1:, k] @ np.linalg.inv(run.covs[:-1, k])
        else:
            generic.append(k)
    if generic:
        z0 = system.z0(run.x[0], run.theta_true[0])
        _, Jr = (replay or _replay_jacobians(system))(z0, run.u.T, np.asarray(params).T)
        Jr = np.asarray(Jr).T.reshape(T, -1, d, d).transpose(0, 1, 3, 2)
        J[:, generic] = Jr[:, generic]
    return J


def contraction_factors(J: np.ndarray) -> np.ndarray:
    """Per step and player the factor of J_t (module doc): σ_max where J_t is symmetric, else the
    spectral radius; shape (T, N_uncertain)."""
    symmetric = np.all(np.isclose(J, J.transpose(0, 1, 3, 2), rtol=1e-12, atol=1e-14), axis=(2, 3))
    sigma = np.linalg.norm(J, ord=2, axis=(2, 3))
    rho = np.max(np.abs(np.linalg.eigvals(J)), axis=2)
    return np.where(symmetric, sigma, rho)


def learners(system, game_policy, params: np.ndarray, runs: dict) -> list[Diagnostic]:
    """``estimator_unstable`` (some factor > 1) or ``estimator_contraction`` per uncertain player
    and learning model (active, passive, any registered model whose players learn)."""
    sc, out = system.scenario, []
    closed = system.family_shape is None and all(
        sc.players[j].estimator.kind in ("gradient_mle", "gaussian") for j in system.uncertain)
    replay = None if closed else _replay_jacobians(system)
    for model, run in runs.items():
        if not MODELS[model].learns:
            continue
        factors = contraction_factors(error_maps(system, game_policy, params, run, replay))
        for k, j in enumerate(system.uncertain):
            name, f = sc.players[j].name, factors[:, k]
            expanding = f > 1 + CONTRACTION_TOLERANCE
            at_least_one = int(np.sum(f >= 1 - CONTRACTION_TOLERANCE))
            t = int(np.argmax(f))
            if expanding.any():
                out.append(Diagnostic(
                    "warning", "estimator_unstable",
                    f"{model}: player '{name}''s estimator expands the estimate error at "
                    f"{int(expanding.sum())} of {sc.horizon} steps (first t = "
                    f"{int(np.argmax(expanding))}; largest per-step factor {f[t]:.4g} at t = {t}; "
                    f"{at_least_one} steps with factor ≥ 1)"
                    + ("; its step α violates Proposition 1's condition σ_max(I − 2αKₜᵀKₜ) < 1 there"
                       if sc.players[j].estimator.kind == "gradient_mle" else ""),
                    model=model, player=name, t=int(np.argmax(expanding)), value=float(f[t])))
            else:
                out.append(Diagnostic(
                    "info", "estimator_contraction",
                    f"{model}: player '{name}''s estimator never expands the estimate error: "
                    f"largest per-step factor {f[t]:.4g} (t = {t}), {at_least_one} steps with "
                    "factor 1 (no contraction)", model=model, player=name, t=t, value=float(f[t])))
    return out


def divergence(scenario: Scenario, game, runs: dict) -> list[Diagnostic]:
    """``non_finite`` stage costs and ``diverging`` estimates, states or costs: beyond
    DIVERGENCE_FACTOR × max(1, ‖θ*‖, initial estimate error) for estimates, × max(1, max|x̄|) of
    the equilibrium nominal for states, and DIVERGENCE_FACTOR² × max(1, |Jⁱ_eq|) for costs."""
    out = []
    names = [p.name for p in scenario.players]
    uncertain = [p.name for p in scenario.players if p.uncertain]
    x_scale = max(1.0, float(np.max(np.abs(game.result.X[:, :scenario.n]))))
    J_eq = np.abs(np.asarray(game.result.cost, float))
    for model, run in runs.items():
        bad = ~np.isfinite(run.stage_cost)
        if bad.any():
            t, i = (int(a) for a in np.argwhere(bad)[0])
            out.append(Diagnostic("error", "non_finite",
                                  f"{model}: player '{names[i]}''s stage cost is not finite at t = {t}",
                                  model=model, player=names[i], t=t))
            continue
        err = np.linalg.norm(run.means - run.theta_true[:, None, :], axis=2)      # (T+1, Nu)
        theta_scale = max(1.0, float(np.max(np.linalg.norm(run.theta_true, axis=1))))
        for k, name in enumerate(uncertain):
            scale = max(theta_scale, float(err[0, k]))
            over = err[:, k] > DIVERGENCE_FACTOR * scale
            if over.any():
                t = int(np.argmax(over))
                out.append(Diagnostic(
                    "error", "diverging",
                    f"{model}: player '{name}''s estimate diverges: its error ‖θ̂ − θ*‖ reaches "
                    f"{err[:, k].max():.3g} (> {DIVERGENCE_FACTOR:g} × {scale:.3g}, first at t = {t})",
                    model=model, player=name, t=t, value=float(err[:, k].max())))
        over = np.max(np.abs(run.x), axis=1) > DIVERGENCE_FACTOR * x_scale
        if over.any():
            t = int(np.argmax(over))
            out.append(Diagnostic(
                "error", "diverging",
                f"{model}: the state diverges: max|x| reaches {np.max(np.abs(run.x)):.3g} (> "
                f"{DIVERGENCE_FACTOR:g} × {x_scale:.3g}, the equilibrium nominal's scale; first at "
                f"t = {t})", model=model, t=t, value=float(np.max(np.abs(run.x)))))
        for i, name in enumerate(names):
            limit = DIVERGENCE_FACTOR ** 2 * max(1.0, J_eq[i])
            if abs(run.total_cost[i]) > limit:
                out.append(Diagnostic(
                    "error", "diverging",
                    f"{model}: player '{name}''s cost {run.total_cost[i]:.3g} exceeds "
                    f"{DIVERGENCE_FACTOR:g}² × max(1, |Jⁱ_eq|) = {limit:.3g}", model=model,
                    player=name, value=float(run.total_cost[i])))
    return out


def no_uncertain_player(scenario: Scenario, runs: dict) -> list[Diagnostic]:
    """With no uncertain player nobody learns: the models coincide (player 1's best response to
    the others' equilibrium laws is its own law); the info says by how much they differ."""
    if any(p.uncertain for p in scenario.players):
        return []
    xs = [r.x for r in runs.values()]
    diff = max((float(np.max(np.abs(a - xs[0]))) for a in xs[1:]), default=0.0)
    return [Diagnostic("info", "no_uncertain_player",
                       "no player is uncertain: nobody learns, so the active, passive and complete "
                       f"models coincide (largest state difference between them {diff:.2e}) and "
                       "there are no estimates to plot", value=diff)]


def closed_loops(scenario: Scenario, system, game, params: np.ndarray, runs: dict,
                 method: str, constraint_tolerance: float = 1e-4) -> list[Diagnostic]:
    """Every check of the executed runs (``params``: the belief system's p_t, game policy and
    learners' families; ``method``: the teaching models' teaching law)."""
    teaching = {model: method for model in runs if MODELS[model].teaches}
    out = divergence(scenario, game, runs) + bound_violations(scenario, runs, teaching) \
        + hard_constraints(scenario, game, runs, constraint_tolerance)
    if system.uncertain:
        out += learners(system, game.policy, params, runs)
    sources: dict[str, str] = {}        # an estimator that diverges or expands: which key sets it
    for d in out:
        if d.code == "estimator_unstable" or d.code == "diverging" and f"'{d.player}''s estimate " in d.message:
            if d.player not in sources:
                sources[d.player] = _estimator_source(scenario, system, d.player)
            d.message += f"; {sources[d.player]}"
    return out + no_uncertain_player(scenario, runs)
