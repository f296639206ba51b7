"""Hard constraints of an :class:`~.problem.ILQProblem` and their augmented-Lagrangian terms.

A :class:`~intentdemo.io.constraint.Constraint` g(x, u, p; κ) ≤ 0 componentwise (= 0 for an
equality; the declaration type a scenario's ``sc.constraint`` makes too) is declared on the
problem (``ILQProblem.constraints``) with a name, the players subject to it (``None``: shared by
all; a tuple of indices: private to those players) and when it holds: ``"stage"`` on
(x_t, u_t, p_t), t = 0..T−1; ``"terminal"`` on x_T (g then depends on x and κ only); ``"both"``.

:func:`augment` builds the unconstrained problem an augmented-Lagrangian (AL) outer loop solves
(:mod:`.augmented_lagrangian`): every player i subject to constraint c gets its own multipliers
λᵢ_c (one per component and step) and penalty μᵢ_c, and its stage (terminal) cost the
Powell–Hestenes–Rockafellar term

    ψ(g; λ, μ) = (‖max(0, λ + μg)‖² − ‖λ‖²) / (2μ)   (inequality),   λᵀg + ½μ‖g‖²   (equality),

whose gradient in (x, u) is λ⁺ᵀ∇g with the multiplier update λ⁺ = max(0, λ + μg) (inequality)
or λ + μg (equality) of :meth:`Augmentation.update`: at a stationary point of the augmented
cost with λ⁺ = λ and g feasible, the KKT conditions of the constrained problem hold with λ.
The LQ approximation takes the terms' Gauss–Newton curvature (ALTRO's): ψ'' ∇gᵀ∇g without
λ⁺ᵀ∇²g (``ILQProblem.gauss_newton``), which would make a collision-avoidance term concave
(∇²(d² − ‖Δp‖²) = −2I) and the LQ games indefinite. The stage multipliers are appended to the per-step parameters p_t, the terminal multipliers
and the penalties to the constants κ: all are inputs of the problem's Functions, so the outer
loop changes numbers, never the maps (built and compiled once).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..io.constraint import WHEN, Constraint
from ..io.errors import SolverError

def refuse_constraints(problem, solver: str, instead: str) -> None:
    """A SolverError if ``problem`` declares constraints, which ``solver`` would ignore."""
    names = [c.name for c in getattr(problem, "constraints", ())]
    if names:
        raise SolverError(f"{problem.name}: {solver} ignores constraints, and the problem declares "
                          f"{', '.join(map(repr, names))}: use {instead}")


def check_constraints(problem) -> tuple[Constraint, ...]:
    """The problem's constraints as a tuple, each checked (a ValueError naming the problem, the
    constraint and the cause): a unique non-empty name, g an SX column of (x, u, p, κ) only
    (of (x, κ) if it holds at the end), ``when`` one of :data:`WHEN`, known players."""
    out, names = [], set()
    N = problem.n_costs
    for c in problem.constraints:
        if not isinstance(c, Constraint):
            raise ValueError(f"{problem.name}: constraints must be Constraint objects, got {c!r}")
        where = f"{problem.name}: constraint {c.name!r}"
        if not isinstance(c.name, str) or not c.name or c.name in names:
            raise ValueError(f"{where}: names must be distinct non-empty strings")
        names.add(c.name)
        if not isinstance(c.g, ca.SX) or not c.g.is_column() or c.g.numel() == 0:
            raise ValueError(f"{where}: g must be a non-empty SX column, got "
                             f"{type(c.g).__name__} {getattr(c.g, 'shape', '')}")
        if c.when not in WHEN:
            raise ValueError(f"{where}: when must be one of {WHEN}, got {c.when!r}")
        players = c.players
        if players is not None:
            players = tuple(int(i) for i in players)
            if not players or len(set(players)) != len(players) \
                    or not all(0 <= i < N for i in players):
                raise ValueError(f"{where}: players must be distinct indices 0..{N - 1} (or None "
                                 f"for a shared constraint), got {c.players}")
        inputs = [problem.x, problem.u, problem.p, problem.constants]
        _require_inputs(c.g, inputs, f"{where}: g depends on symbols that are not a state, "
                        "control, parameter or constant of the problem")
        if c.terminal:
            _require_inputs(c.g, [problem.x, problem.constants],
                            f"{where}: holds at the end (when={c.when!r}) but g depends on "
                            "controls or parameters, which x_T has none of")
        out.append(dataclasses.replace(c, players=players))
    return tuple(out)


def _require_inputs(g: ca.SX, inputs: list, message: str) -> None:
    f = ca.Function("g", inputs, [g], {"allow_free": True})
    if f.has_free():
        raise ValueError(f"{message}: {', '.join(str(s) for s in f.free_sx())}")


def phr_term(g: ca.SX, lam: ca.SX, mu: ca.SX, equality: bool) -> tuple[ca.SX, ca.SX]:
    """ψ(g; λ, μ) of the module docstring and its derivative in g, λ⁺ (the multiplier its
    gradient λ⁺ᵀ∇g carries)."""
    if equality:
        return ca.dot(lam, g) + 0.5 * mu * ca.sumsqr(g), lam + mu * g
    plus = ca.fmax(0, lam + mu * g)
    return (ca.sumsqr(plus) - ca.sumsqr(lam)) / (2 * mu), plus


@dataclass(frozen=True)
class Term:
    """The multipliers of one (constraint, player) pair: columns ``stage`` of the appended
    per-step parameters and entries ``terminal`` of the appended constants (None where the
    constraint does not hold there), its penalty at entry ``penalty`` of the penalties."""

    constraint: int
    player: int
    stage: slice | None
    terminal: slice | None
    penalty: int


@dataclass
class Multipliers:
    """λ of every stage term (T, Σ sizes), of every terminal term (Σ sizes,) and μ per term."""

    stage: np.ndarray
    terminal: np.ndarray
    penalty: np.ndarray

    def copy(self) -> Multipliers:
        return Multipliers(self.stage.copy(), self.terminal.copy(), self.penalty.copy())


@dataclass
class Augmentation:
    """A constrained problem's augmented (unconstrained) twin, and where its multipliers sit.

    ``problem``: per-step parameters (p, λ_stage), constants (κ, λ_terminal, μ), player i's
    costs cᵢ + Σ_c ψ, no constraints."""

    base: object
    problem: object
    terms: list[Term]

    def start(self, penalty: float, multipliers: dict | None = None,
              penalties: dict | None = None) -> Multipliers:
        """λ from ``multipliers`` (constraint name → player → {"stage": (T, size), "terminal":
        (size,)}) and μ from ``penalties`` (name → player → μ), as a constrained result holds
        them, where they have them; else λ = 0 and μ = ``penalty``."""
        T = self.base.horizon
        n_stage = self.problem.n_p - self.base.n_p
        n_terminal = self.problem.constants.numel() - self.base.constants.numel() - len(self.terms)
        lam = Multipliers(np.zeros((T, n_stage)), np.zeros(n_terminal),
                          np.full(len(self.terms), float(penalty)))
        for term in self.terms:
            name = self.base.constraints[term.constraint].name
            lam.penalty[term.penalty] = (penalties or {}).get(name, {}).get(term.player, penalty)
            given = (multipliers or {}).get(name, {}).get(term.player, {})
            if term.stage is not None and "stage" in given:
                lam.stage[:, term.stage] = given["stage"]
            if term.terminal is not None and "terminal" in given:
                lam.terminal[term.terminal] = given["terminal"]
        return lam

    def params(self, base_params: np.ndarray, lam: Multipliers) -> np.ndarray:
        """The augmented problem's per-step parameters (p_t, λ_t)."""
        return np.hstack([base_params, lam.stage])

    def at(self, lam: Multipliers):
        """The augmented problem at these terminal multipliers and penalties (same maps)."""
        values = np.concatenate([self.base.constant_values, lam.terminal, lam.penalty])
        return self.problem.with_constant_values(values)

    def update(self, lam: Multipliers, G: np.ndarray, GT: np.ndarray) -> Multipliers:
        """λ⁺ of the module docstring from the constraint values (G (T, ·), GT) of the base
        problem's :meth:`~.problem.ILQProblem.constraint_values`; μ unchanged."""
        new, (stage, terminal) = lam.copy(), rows(self.base.constraints)
        for term in self.terms:
            c, mu = self.base.constraints[term.constraint], lam.penalty[term.penalty]
            if term.stage is not None:
                step = lam.stage[:, term.stage] + mu * G[:, stage[term.constraint]]
                new.stage[:, term.stage] = step if c.equality else np.maximum(step, 0.0)
            if term.terminal is not None:
                step = lam.terminal[term.terminal] + mu * GT[terminal[term.constraint]]
                new.terminal[term.terminal] = step if c.equality else np.maximum(step, 0.0)
        return new

    def multipliers_of(self, lam: Multipliers, term: Term) -> dict:
        """The term's multipliers: {"stage": (T, size), "terminal": (size,)} where it holds."""
        out = {}
        if term.stage is not None:
            out["stage"] = lam.stage[:, term.stage].copy()
        if term.terminal is not None:
            out["terminal"] = lam.terminal[term.terminal].copy()
        return out


def augment(problem) -> Augmentation:
    """The :class:`Augmentation` of a problem with constraints (module docstring)."""
    N = problem.n_costs
    costs = {False: list(problem.stage_costs), True: list(problem.terminal_costs)}
    lams = {False: [], True: []}       # the stage multipliers (into p), the terminal ones (into κ)
    penalties, terms, gauss_newton = [], [], []
    for k, c in enumerate(problem.constraints):
        for i in c.subject(N):
            mu, where = ca.SX.sym(f"mu_c{k}_p{i + 1}"), {}
            for end, holds in ((False, c.stage), (True, c.terminal)):
                where[end] = None
                if holds:
                    start = sum(lam.numel() for lam in lams[end])
                    lam = ca.SX.sym(f"lambda{'_T' if end else ''}_c{k}_p{i + 1}", c.size)
                    lams[end].append(lam)
                    psi, plus = phr_term(c.g, lam, mu, c.equality)
                    costs[end][i] = costs[end][i] + psi
                    gauss_newton.append((i, end, c.g, plus))
                    where[end] = slice(start, start + c.size)
            terms.append(Term(k, i, where[False], where[True], len(penalties)))
            penalties.append(mu)
    n_terminal = sum(lam.numel() for lam in lams[True])
    constants = ca.vertcat(problem.constants, *lams[True], *penalties)
    values = np.concatenate([problem.constant_values, np.zeros(n_terminal),
                             np.ones(len(penalties))])
    augmented = dataclasses.replace(
        problem, p=ca.vertcat(problem.p, *lams[False]), stage_costs=costs[False],
        terminal_costs=costs[True], constants=constants, constant_values=values,
        constraints=(), gauss_newton=tuple(gauss_newton), name=f"{problem.name}_al")
    return Augmentation(problem, augmented, terms)


def rows(constraints) -> tuple[list, list]:
    """Each constraint's rows in :meth:`~.problem.ILQProblem.constraint_values`: a slice of the
    stage columns and one of the terminal entries (None where it does not hold)."""
    stage, terminal, s, t = [], [], 0, 0
    for c in constraints:
        stage.append(slice(s, s + c.size) if c.stage else None)
        terminal.append(slice(t, t + c.size) if c.terminal else None)
        s, t = s + c.size * c.stage, t + c.size * c.terminal
    return stage, terminal


@dataclass
class ConstraintReport:
    """One constraint along a trajectory: its largest violation (max(0, g) or |g|) with the step
    (T for x_T) and component where it is, and the steps where it is active (some component
    with g ≥ −tolerance; every step of an equality)."""

    name: str
    players: tuple[int, ...] | None
    equality: bool
    max_violation: float
    step: int
    component: int
    active_steps: list[int]


def report(constraints, G: np.ndarray, GT: np.ndarray, tolerance: float, where: str
           ) -> list[ConstraintReport]:
    """The :class:`ConstraintReport` of every constraint from the values (G, GT) of
    :meth:`~.problem.ILQProblem.constraint_values`; a SolverError naming the constraint, the
    step and the component (and ``where``) if any value is not finite."""
    out = []
    T = G.shape[0]
    for c, s, t in zip(constraints, *rows(constraints)):
        values = np.vstack([G[:, s] if s is not None else np.zeros((0, c.size)),
                            GT[t][None] if t is not None else np.zeros((0, c.size))])
        steps = np.r_[np.arange(T) if s is not None else [], [T] if t is not None else []]
        bad = np.argwhere(~np.isfinite(values))
        if bad.size:
            k, j = bad[0]
            raise SolverError(f"{where}: constraint {c.name!r} is {values[k, j]} at step "
                              f"t = {int(steps[k])} (component {j}): g must be finite")
        v = c.violation(values)
        k, j = np.unravel_index(int(np.argmax(v)), v.shape)
        active = np.ones(len(steps), bool) if c.equality else (values >= -tolerance).any(axis=1)
        out.append(ConstraintReport(c.name, c.players, c.equality, float(v[k, j]),
                                    int(steps[k]), int(j), [int(x) for x in steps[active]]))
    return out
