"""Scenarios: a game with intent uncertainty, declared with CasADi symbols.

A scenario declares the physical state x, each player's control uⁱ, the intent θ ∈ ℝᵈ, the
discrete-time dynamics x⁺ = f(x, u) (or a continuous rate with a stated discretisation), every
player's stage cost cⁱ(x, u; θ) and terminal cost cⁱ_T(x; θ), and for every uncertain player the
estimator that updates its estimate θ̂ʲ from player 1's observed action. Player 1 (the first one
declared) is the certain player and knows θ*. Any player's cost may depend on θ: an uncertain
player evaluates it at its own estimate, a certain player at θ*.

A scenario file shipped in ``intentdemo.scenarios`` (the repository's ``scenarios/``; selected by
name) or anywhere (selected by path) defines ``PARAMETERS`` (the
default numbers, each overridable from a config), ``build(p) -> Scenario`` and optionally
the x–y scene hooks ``scene``, ``bodies`` and ``draw`` (:mod:`~intentdemo.figures.scene`). Every symbol
may carry a unit and a display label, which every figure and results.json use::

    sc = ScenarioBuilder("my_game", dt=0.1, horizon=40)
    px, vx = sc.state("px vx", unit=["m", "m/s"], label=["position", "velocity"])
    goal, = sc.intent("goal", unit="m", label="goal position")
    a1, = sc.player("leader", "a", unit="m/s²")
    a2, = sc.player("follower", "a", unit="m/s²", estimator=GradientMLE(step=0.1, initial=[0.0]))
    sc.continuous_dynamics([vx, a1 + a2], method="rk4")
    w = sc.constant("effort_weight", 1.0)      # a number the Functions take as an input
    sc.cost("leader", stage=(px - goal) ** 2 + w * a1 ** 2)
    ...
    return sc.build(x0=[0, 0], theta=[1.0])

A *constant* (``sc.constant(name, value)``) is a number of the expressions that may change
without changing their structure, typically a cost weight: it is a symbol κ in the expressions and
an input of the game's and the demonstration's Functions (:class:`~intentdemo.solvers.problem.ILQProblem`'s
constants), so runs that differ only in constants (a sweep over the weight) build and compile
those Functions once. A number Python decides with (a comparison, a size, a branch) stays a plain
number. Everything else sees the expressions at the constants' values
(:meth:`Scenario.fix_constants`, :meth:`Scenario.dynamics_function`, :meth:`Scenario.cost_functions`).
"""

from __future__ import annotations

import hashlib
import importlib.util
import sys
import traceback
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import Any, Callable, Sequence

import casadi as ca
import numpy as np

from ..io.catalog import shipped_scenarios
from ..io.constraint import WHEN, Constraint
from .discretize import discretize
from ..io.errors import IntentDemoError, ScenarioError
from ..io.resources import RecentCache
from .estimators import Estimator, finite_vector


@dataclass(frozen=True)
class Quantity:
    """How a declared symbol is shown: its name, its unit ('' when dimensionless or unstated)
    and its display label (the name when none was given)."""

    name: str        #: the symbol's name, as declared
    unit: str = ""   #: its unit ('' when dimensionless or unstated)
    label: str = ""  #: its display label ('' for the name)

    @property
    def text(self) -> str:
        """The display label, or the name when none was given."""
        return self.label or self.name

    @property
    def axis_label(self) -> str:
        """'label [unit]', or the label alone without a unit."""
        return f"{self.text} [{self.unit}]" if self.unit else self.text

    def to_dict(self) -> dict:
        """As results.json records it: ``{"name", "unit", "label"}``."""
        return {"name": self.name, "unit": self.unit, "label": self.text}

    @classmethod
    def from_dict(cls, d: dict) -> "Quantity":
        """Read back from :meth:`to_dict`'s form."""
        return cls(d["name"], d.get("unit", ""), d.get("label", ""))


@dataclass(frozen=True)
class Player:
    """One player: its control symbols, costs and (if uncertain) its estimator."""

    name: str
    control_names: tuple[str, ...]
    u: ca.SX
    stage_cost: ca.SX
    terminal_cost: ca.SX
    estimator: Estimator | None = None
    controls: tuple[Quantity, ...] = ()   # units and labels of the controls (default: names)

    def __post_init__(self):
        if not self.controls:
            object.__setattr__(self, "controls", tuple(Quantity(n) for n in self.control_names))

    @property
    def uncertain(self) -> bool:
        return self.estimator is not None

    @property
    def m(self) -> int:
        return self.u.numel()


@dataclass(frozen=True)
class Bounds:
    """Optional box bounds on a player's control (enforced by the NLP only)."""

    lower: np.ndarray
    upper: np.ndarray


@dataclass(frozen=True)
class ScenarioNumbers:
    """A scenario's numbers outside its expressions (:meth:`Scenario.numbers`), and the
    :attr:`Scenario.structure` they belong to: what a scenario of that structure needs to
    become this one (:meth:`Scenario.with_numbers`, :func:`shared_scenario`)."""

    structure: str
    x0: np.ndarray
    theta_true: np.ndarray
    parameters: dict
    control_bounds: dict
    constant_values: np.ndarray
    estimators: tuple            # per player (None for a certain one)
    path_bounds: tuple           # (lower, upper) per path constraint
    source: str
    description: str


@dataclass
class Scenario:
    """A declared game: symbols, discrete dynamics, costs, estimators and default numbers.

    ``f`` is the discrete map x_{t+1} = f(x_t, u_t) with u the joint control (u¹, …, uᴺ);
    every cost is an SX expression of (x, u, θ) (stage) or (x, θ) (terminal). Any expression may
    also use the declared constants κ (``constants``, with ``constant_values``).
    """

    name: str                        #: the scenario's name
    description: str                 #: one line on what it is
    x: ca.SX                         #: the state x (n × 1)
    state_names: tuple[str, ...]     #: x's components, in order
    theta: ca.SX                     #: the intent θ (d × 1)
    theta_names: tuple[str, ...]     #: θ's components, in order
    players: list[Player]            #: player 1 (certain) first, then the others in order
    x_next: ca.SX                    #: x⁺ = f(x, u), an expression of x and the joint u
    dt: float                        #: the time step
    horizon: int                     #: T, the number of steps
    x0: np.ndarray                   #: the initial state x₀ (n,)
    theta_true: np.ndarray           #: player 1's true intent θ* (d,)
    parameters: dict[str, Any] = field(default_factory=dict)  #: the numbers ``build`` was given
    control_bounds: dict[str, Bounds] = field(default_factory=dict)  #: player -> box bounds on uⁱ
    #: (name, h(x, u), lower, upper): path constraints lower ≤ h ≤ upper at every step
    path_constraints: list[tuple[str, ca.SX, float, float]] = field(default_factory=list)
    source: str = ""                 #: the scenario file it came from ('' if built in code)
    states: tuple[Quantity, ...] = ()     #: units and labels of x (default: the names)
    intents: tuple[Quantity, ...] = ()    #: units and labels of θ (default: the names)
    constants: ca.SX = field(default_factory=lambda: ca.SX(0, 1))   #: κ (``ScenarioBuilder.constant``)
    constant_values: np.ndarray = field(default_factory=lambda: np.zeros(0))  #: κ's values
    constraints: list[Constraint] = field(default_factory=list)  #: hard (``sc.constraint``), on (x, u, θ)

    def __post_init__(self):
        self.states = self.states or tuple(Quantity(n) for n in self.state_names)
        self.intents = self.intents or tuple(Quantity(n) for n in self.theta_names)

    @property
    def n(self) -> int:
        """The state dimension."""
        return self.x.numel()

    @property
    def d(self) -> int:
        """The intent dimension."""
        return self.theta.numel()

    @property
    def u(self) -> ca.SX:
        """The joint control u = (u¹, …, uᴺ)."""
        return ca.vertcat(*[p.u for p in self.players])

    @property
    def control_sizes(self) -> list[int]:
        """mᵢ, each player's control dimension, in player order."""
        return [p.m for p in self.players]

    def control_slices(self) -> list[slice]:
        """Each player's block uⁱ of the joint control u, in player order."""
        out, start = [], 0
        for m in self.control_sizes:
            out.append(slice(start, start + m))
            start += m
        return out

    def player_index(self, name: str) -> int:
        """The index of the player called ``name`` (0 is player 1); a ScenarioError if none."""
        for i, p in enumerate(self.players):
            if p.name == name:
                return i
        raise ScenarioError(f"scenario '{self.name}' has no player '{name}' "
                            f"(players: {', '.join(p.name for p in self.players)})")

    def symbols(self) -> dict:
        """Units and labels of every symbol, as results.json records them."""
        return {"state": [q.to_dict() for q in self.states],
                "intent": [q.to_dict() for q in self.intents],
                "controls": {p.name: [q.to_dict() for q in p.controls] for p in self.players}}

    def fix_constants(self, expr: ca.SX) -> ca.SX:
        """``expr`` (any of the scenario's expressions) with every constant κ at its value."""
        return ca.substitute(expr, self.constants, ca.DM(self.constant_values))

    def inlined(self) -> "Scenario":
        """This scenario with its constants' values written into the expressions and no
        constants (what a scenario declaring plain numbers builds)."""
        fix = self.fix_constants
        players = [replace(p, stage_cost=fix(p.stage_cost), terminal_cost=fix(p.terminal_cost))
                   for p in self.players]
        return replace(self, players=players, x_next=fix(self.x_next),
                       path_constraints=[(n, fix(h), lo, hi) for n, h, lo, hi in self.path_constraints],
                       constraints=[replace(c, g=fix(c.g)) for c in self.constraints],
                       constants=ca.SX(0, 1), constant_values=np.zeros(0))

    @cached_property
    def structure(self) -> str:
        """A hash of what the scenario's expressions are: the dynamics, costs and constraints
        (κ as symbols), the names, sizes, dt, the horizon and the estimators' kinds and numbers
        but their priors (:func:`_estimator_structure`). Not in it: x₀, θ*, the priors, the
        constants' values, the control bounds, the path constraints' bounds and the parameters,
        the numbers outside the expressions (:meth:`with_numbers`)."""
        inputs = [self.x, self.u, self.theta, self.constants]
        outputs = [self.x_next, *(p.stage_cost for p in self.players),
                   *(p.terminal_cost for p in self.players),
                   *(h for _, h, _, _ in self.path_constraints), *(c.g for c in self.constraints)]
        parts = [ca.Function("structure", inputs, outputs).serialize(), self.name,
                 repr((self.state_names, self.theta_names, self.dt, self.horizon,
                       [(p.name, p.control_names) for p in self.players],
                       [name for name, *_ in self.path_constraints],
                       [(c.name, c.players, c.when, c.equality) for c in self.constraints]))]
        parts += [_estimator_structure(p.estimator, self.d) for p in self.players if p.uncertain]
        return hashlib.sha256("\0".join(parts).encode()).hexdigest()

    def numbers(self) -> ScenarioNumbers:
        """The scenario's numbers outside its expressions, with its :attr:`structure`."""
        return ScenarioNumbers(self.structure, self.x0, self.theta_true, self.parameters,
                               self.control_bounds, self.constant_values,
                               tuple(p.estimator for p in self.players),
                               tuple((lo, hi) for *_, lo, hi in self.path_constraints),
                               self.source, self.description)

    def with_numbers(self, numbers: ScenarioNumbers) -> Scenario:
        """This scenario's symbols and expressions with the numbers of another scenario of the
        same :attr:`structure` (x₀, θ*, the estimators and their priors, the constants' values,
        the bounds, the parameters): everything built from the expressions is valid for both."""
        out = replace(self, x0=numbers.x0, theta_true=numbers.theta_true,
                      parameters=numbers.parameters, control_bounds=numbers.control_bounds,
                      constant_values=numbers.constant_values, source=numbers.source,
                      description=numbers.description,
                      players=[replace(p, estimator=e)
                               for p, e in zip(self.players, numbers.estimators)],
                      path_constraints=[(name, h, lo, hi) for (name, h, _, _), (lo, hi)
                                        in zip(self.path_constraints, numbers.path_bounds)])
        out.__dict__["structure"] = self.structure
        return out

    def _function(self, name, inputs, names, output, out_name, with_constants):
        """Function of ``inputs`` and κ (``with_constants``), else of ``inputs`` at κ's values;
        made once per structure and constants' values (scenarios of one structure share their
        symbols, :func:`load_scenario`)."""
        key = (self.structure, name, with_constants,
               None if with_constants else self.constant_values.tobytes())
        f = _functions.get(key)
        if f is None:
            if with_constants:
                f = ca.Function(name, [*inputs, self.constants], [output], [*names, "kappa"],
                                [out_name])
            else:
                f = ca.Function(name, inputs, [self.fix_constants(output)], names, [out_name])
            _functions.put(key, f)
        return f

    def dynamics_function(self, with_constants: bool = False) -> ca.Function:
        """f(x, u) -> x⁺ as a CasADi Function (``with_constants``: f(x, u, κ))."""
        return self._function("f", [self.x, self.u], ["x", "u"], self.x_next, "x_next",
                              with_constants)

    def cost_functions(self, with_constants: bool = False) -> tuple[ca.Function, ca.Function]:
        """(c(x, u, θ) -> [N], c_T(x, θ) -> [N]) for all players, evaluated at one θ
        (``with_constants``: κ is one more, last input)."""
        stage = ca.vertcat(*[p.stage_cost for p in self.players])
        term = ca.vertcat(*[p.terminal_cost for p in self.players])
        return (self._function("c", [self.x, self.u, self.theta], ["x", "u", "theta"], stage, "c",
                               with_constants),
                self._function("c_T", [self.x, self.theta], ["x", "theta"], term, "c_T",
                               with_constants))


def _names(names: str | Sequence[str]) -> list[str]:
    out = names.split() if isinstance(names, str) else list(names)
    if not out or len(set(out)) != len(out):
        raise ScenarioError(f"names must be non-empty and distinct, got {out!r}")
    return out


def _quantities(names: list[str], unit, label, where: str) -> list[Quantity]:
    """One Quantity per name: ``unit`` is one string for all names or one per name; ``label``
    one per name (a string only for a single name)."""
    def per_name(value, what, shared):
        if value is None:
            return [""] * len(names)
        if isinstance(value, str):
            if shared or len(names) == 1:
                return [value] * len(names)
            raise ScenarioError(f"{where}: one {what} string for {len(names)} names {names}: "
                                f"give a list of {len(names)}")
        value = list(value)
        if len(value) != len(names) or not all(isinstance(v, str) for v in value):
            raise ScenarioError(f"{where}: {what} must be a string or a list of {len(names)} "
                                f"strings (one per name {names}), got {value!r}")
        return value
    return [Quantity(n, u, lab) for n, u, lab in
            zip(names, per_name(unit, "unit", True), per_name(label, "label", False))]


class ScenarioBuilder:
    """Declare a scenario step by step; ``build`` validates it and returns a Scenario."""

    def __init__(self, name: str, *, dt: float, horizon: int, description: str = ""):
        if not (np.isfinite(dt) and dt > 0):
            raise ScenarioError(f"scenario '{name}': dt must be a positive number, got {dt!r}")
        if int(horizon) != horizon or horizon < 1:
            raise ScenarioError(f"scenario '{name}': horizon must be a positive integer, got {horizon!r}")
        self.name, self.dt, self.horizon, self.description = name, float(dt), int(horizon), description
        self._x: list[ca.SX] = []
        self._x_names: list[str] = []
        self._states: list[Quantity] = []
        self._theta: list[ca.SX] = []
        self._theta_names: list[str] = []
        self._intents: list[Quantity] = []
        self._players: list[dict] = []
        self._x_next: ca.SX | None = None
        self._bounds: dict[str, Bounds] = {}
        self._constraints: list[tuple[str, ca.SX, float, float]] = []
        self._hard: list[Constraint] = []
        self._constants: list[ca.SX] = []
        self._constant_values: list[float] = []

    # -- symbols -------------------------------------------------------------------------------
    def state(self, names: str | Sequence[str], *, unit: str | Sequence[str] | None = None,
              label: str | Sequence[str] | None = None) -> list[ca.SX]:
        """Declare physical state components; returns one SX symbol per name. ``unit``: one
        unit for all names or one per name; ``label``: a display label per name."""
        names = _names(names)
        self._states += _quantities(names, unit, label, f"scenario '{self.name}', state {names}")
        syms = [ca.SX.sym(n) for n in names]
        self._x += syms
        self._x_names += names
        return syms

    def intent(self, names: str | Sequence[str], *, unit: str | Sequence[str] | None = None,
               label: str | Sequence[str] | None = None) -> list[ca.SX]:
        """Declare the intent θ (player 1's private cost parameter), with units and labels as
        :meth:`state`."""
        names = _names(names)
        self._intents += _quantities(names, unit, label, f"scenario '{self.name}', intent {names}")
        syms = [ca.SX.sym(n) for n in names]
        self._theta += syms
        self._theta_names += names
        return syms

    def player(self, name: str, controls: str | Sequence[str], *,
               estimator: Estimator | None = None, unit: str | Sequence[str] | None = None,
               label: str | Sequence[str] | None = None) -> list[ca.SX]:
        """Declare a player and its controls (units and labels as :meth:`state`). The first
        player is the certain player 1."""
        if any(p["name"] == name for p in self._players):
            raise ScenarioError(f"scenario '{self.name}': player '{name}' declared twice")
        if not self._players and estimator is not None:
            raise ScenarioError(f"scenario '{self.name}': the first player ('{name}') is the certain "
                                "player 1 and cannot have an estimator")
        names = _names(controls)
        quantities = _quantities(names, unit, label, f"scenario '{self.name}', player '{name}'")
        syms = [ca.SX.sym(f"{name}_{c}") for c in names]
        self._players.append(dict(name=name, control_names=tuple(names), u=ca.vertcat(*syms),
                                  estimator=estimator, stage=None, terminal=None,
                                  controls=tuple(quantities)))
        return syms

    def constant(self, name: str, value) -> ca.SX:
        """Declare a constant κ: a number of the dynamics, costs or constraints (a cost weight)
        that may change without changing their structure. Returns the SX symbol to write in
        its place; the game's and the demonstration's Functions take it as an input, so runs
        differing only in constants build (and compile) them once. Keep numbers that Python
        decides with (comparisons, sizes, branches) plain numbers."""
        where = f"scenario '{self.name}', constant '{name}'"
        if not isinstance(name, str) or not name.isidentifier():
            raise ScenarioError(f"scenario '{self.name}': a constant's name must be an identifier, "
                                f"got {name!r}")
        taken = {str(s) for s in self._x + self._theta + self._constants} \
            | {str(s) for p in self._players for s in ca.symvar(p["u"])}
        if name in taken:
            raise ScenarioError(f"{where}: the name is already declared")
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)) \
                or not np.isfinite(value):
            raise ScenarioError(f"{where}: the value must be a finite number, got {value!r}")
        symbol = ca.SX.sym(name)
        self._constants.append(symbol)
        self._constant_values.append(float(value))
        return symbol

    # -- dynamics and costs ----------------------------------------------------------------------
    def continuous_dynamics(self, rate, *, method: str = "rk4", substeps: int = 1) -> None:
        """ẋ = rate(x, u), discretised with ``method`` ('euler' | 'rk4') and ``substeps`` per dt."""
        x, u, k = ca.vertcat(*self._x), self._u(), ca.vertcat(ca.SX(0, 1), *self._constants)
        rate = ca.vertcat(*rate) if isinstance(rate, (list, tuple)) else rate
        self._check_expr(rate, "dynamics rate", (x.numel(), 1), allow_theta=False)
        f = ca.Function("rate", [x, u, k], [rate])
        self._x_next = discretize(lambda xs, us: f(xs, us, k), x, u, self.dt, method, substeps)

    def discrete_dynamics(self, x_next) -> None:
        """x⁺ = x_next(x, u) given directly."""
        x_next = ca.vertcat(*x_next) if isinstance(x_next, (list, tuple)) else x_next
        self._check_expr(x_next, "discrete dynamics", (len(self._x), 1), allow_theta=False)
        self._x_next = x_next

    def cost(self, player: str, *, stage, terminal=0) -> None:
        """Player's stage cost cⁱ(x, u; θ) (t = 0..T−1) and terminal cost cⁱ_T(x; θ) (t = T)."""
        p = self._player(player)
        stage, terminal = ca.SX(stage), ca.SX(terminal)
        self._check_expr(stage, f"stage cost of player '{player}'", (1, 1))
        self._check_expr(terminal, f"terminal cost of player '{player}'", (1, 1), allow_u=False)
        p["stage"], p["terminal"] = stage, terminal

    def control_bounds(self, player: str, lower, upper) -> None:
        """Box bounds on a player's control (the NLP enforces them; LQ/iLQ solvers cannot)."""
        p = self._player(player)
        lo, hi = np.broadcast_to(np.asarray(lower, float), (p["u"].numel(),)), \
            np.broadcast_to(np.asarray(upper, float), (p["u"].numel(),))
        if np.any(lo > hi):
            raise ScenarioError(f"scenario '{self.name}': control bounds of player '{player}' "
                                f"have lower > upper ({lo} > {hi})")
        self._bounds[player] = Bounds(lo.copy(), hi.copy())

    def path_constraint(self, name: str, expr, lower: float = 0.0, upper: float = np.inf) -> None:
        """A path constraint lower ≤ h(x, u) ≤ upper at every t (the NLP enforces it)."""
        expr = ca.SX(expr)
        self._check_expr(expr, f"path constraint '{name}'", (1, 1))
        self._constraints.append((name, expr, float(lower), float(upper)))

    def constraint(self, name: str, g, players: str | Sequence[str] | None = None, *,
                   when: str = "stage", equality: bool = False) -> None:
        """A hard constraint g(x, u, θ) ≤ 0 componentwise (``equality``: = 0), g a CasADi
        expression (a scalar or a column; a list is stacked) of states, controls, intents and
        constants, at every stage (``when="stage"``), at the end (``"terminal"``: of x and θ
        only) or both. ``players``: None for a constraint shared by every player (a minimum
        distance), else the name(s) of the players subject to it (a player's own actuator
        limit). Every solver of the game and of player 1's demonstration enforces it
        (docs/constraints.md)."""
        where = f"scenario '{self.name}': constraint '{name}'"
        if not isinstance(name, str) or not name.strip():
            raise ScenarioError(f"scenario '{self.name}': a constraint's name must be a non-empty "
                                f"string, got {name!r}")
        if any(c.name == name for c in self._hard):
            raise ScenarioError(f"{where}: declared twice (names must be distinct)")
        if when not in WHEN:
            raise ScenarioError(f"{where}: when must be one of {', '.join(WHEN)}, "
                                f"got {when!r}")
        if not isinstance(equality, (bool, np.bool_)):
            raise ScenarioError(f"{where}: equality must be true or false, got {equality!r}")
        try:
            g = ca.SX(ca.vertcat(*g) if isinstance(g, (list, tuple)) else g)
        except (NotImplementedError, RuntimeError, TypeError) as exc:
            raise ScenarioError(f"{where}: g must be a CasADi expression (SX), a number or a list "
                                f"of them, got {type(g).__name__} ({exc})") from None
        if g.numel() == 0 or g.shape[1] != 1:
            raise ScenarioError(f"{where}: g has shape {g.shape}: give a scalar or a column "
                                "(stack components with ca.vertcat or a list)")
        self._check_expr(g, f"constraint '{name}'", g.shape)
        if when != "stage" and self._players and ca.depends_on(g, self._u()):
            raise ScenarioError(f"{where}: holds at the end (when={when!r}) but g depends on "
                                "controls, which x_T has none of (use when='stage', or split it)")
        names = [p["name"] for p in self._players]
        if players is not None:
            given = [players] if isinstance(players, str) else list(players)
            unknown = [p for p in given if p not in names]
            if unknown or not given or len(set(given)) != len(given):
                raise ScenarioError(
                    f"{where}: " + (f"unknown player '{unknown[0]}'" if unknown else
                                    f"players must be distinct names, got {given!r}")
                    + f" (players: {', '.join(names)}; None for a constraint shared by all)")
            players = tuple(names.index(p) for p in given)
        self._hard.append(Constraint(name, g, players, when, bool(equality)))

    # -- finish ----------------------------------------------------------------------------------
    def build(self, *, x0, theta, parameters: dict | None = None) -> Scenario:
        """The declared game with initial state x₀ = ``x0`` and true intent θ* = ``theta``: a
        ScenarioError names what is missing (a state, θ, a second player, the dynamics, a cost)
        or wrong (an estimator's or a vector's size)."""
        where = f"scenario '{self.name}'"
        if not self._x:
            raise ScenarioError(f"{where}: no state declared")
        if not self._theta:
            raise ScenarioError(f"{where}: no intent θ declared")
        if len(self._players) < 2:
            raise ScenarioError(f"{where}: a game needs at least two players")
        if self._x_next is None:
            raise ScenarioError(f"{where}: no dynamics declared")
        for p in self._players:
            if p["stage"] is None:
                raise ScenarioError(f"{where}: player '{p['name']}' has no cost")
            if p["estimator"] is not None:
                p["estimator"].validate(len(self._theta), len(self._players[0]["control_names"]),
                                        f"{where}, player '{p['name']}'")
        x0 = finite_vector(x0, len(self._x), f"{where}: x0")
        theta = finite_vector(theta, len(self._theta), f"{where}: theta")
        players = [Player(p["name"], p["control_names"], p["u"], p["stage"], p["terminal"],
                          p["estimator"], p["controls"]) for p in self._players]
        return Scenario(self.name, self.description, ca.vertcat(*self._x), tuple(self._x_names),
                        ca.vertcat(*self._theta), tuple(self._theta_names), players, self._x_next,
                        self.dt, self.horizon, x0, theta, dict(parameters or {}), dict(self._bounds),
                        list(self._constraints), states=tuple(self._states),
                        intents=tuple(self._intents), constants=ca.vertcat(ca.SX(0, 1), *self._constants),
                        constant_values=np.array(self._constant_values, float),
                        constraints=list(self._hard))

    # -- helpers -----------------------------------------------------------------------------------
    def _u(self) -> ca.SX:
        return ca.vertcat(*[p["u"] for p in self._players])

    def _player(self, name: str) -> dict:
        for p in self._players:
            if p["name"] == name:
                return p
        raise ScenarioError(f"scenario '{self.name}': unknown player '{name}'")

    def _check_expr(self, expr, what, shape, *, allow_theta=True, allow_u=True):
        if expr.shape != shape:
            raise ScenarioError(f"scenario '{self.name}': {what} has shape {expr.shape}, expected {shape}")
        allowed = list(self._x) + (list(self._theta) if allow_theta else []) + self._constants
        names = {s.name() for s in allowed}
        if allow_u:
            names.update(s.name() for p in self._players for s in ca.symvar(p["u"]))
        free = {s.name() for s in ca.symvar(expr)} - names
        if free:
            extra = "" if allow_theta else " (dynamics may not depend on θ)"
            raise ScenarioError(f"scenario '{self.name}': {what} uses undeclared or disallowed "
                                f"symbols {sorted(free)}{extra}")


# -- loading scenario files -------------------------------------------------------------------------
def scenario_file(name_or_path: str, *, where: str = "scenario") -> Path:
    """The file of a scenario given by shipped name or by path to a .py file."""
    path = Path(name_or_path)
    if path.suffix != ".py":
        shipped = shipped_scenarios()
        if name_or_path not in shipped:
            raise ScenarioError(f"{where}: unknown scenario '{name_or_path}' (shipped: "
                                f"{', '.join(shipped)}; or give a path to a .py file)")
        path = shipped[name_or_path]
    if not path.is_file():
        raise ScenarioError(f"{where}: scenario file {path} not found")
    return path


def user_error(exc: BaseException, path: Path, where: str) -> ScenarioError:
    """``exc`` raised by the code of scenario file ``path`` as one message, "scenario file X,
    line N: <the error>", N being the file's innermost line on the way to the error."""
    if isinstance(exc, SyntaxError) and exc.filename and Path(exc.filename).resolve() == path.resolve():
        line, text = exc.lineno, f"SyntaxError: {exc.msg}"
    else:
        lines = [f.lineno for f in traceback.extract_tb(exc.__traceback__)
                 if Path(f.filename).resolve() == path.resolve()]
        line = lines[-1] if lines else None
        text = str(exc) if isinstance(exc, IntentDemoError) else f"{type(exc).__name__}: {exc}"
    return ScenarioError(f"{where}: scenario file {path}{f', line {line}' if line else ''}: {text}")


def scenario_module(name_or_path: str, *, where: str = "scenario"):
    """Import a scenario module by shipped name or by path to a .py file; any
    failure of the file (syntax, an exception at import, a missing module, no ``PARAMETERS``
    mapping or ``build`` function) is one ScenarioError naming the file and line."""
    path = scenario_file(name_or_path, where=where)
    mod_name = f"intentdemo_scenario_{path.stem}_{abs(hash(str(path.resolve())))}"
    if mod_name in sys.modules:
        return sys.modules[mod_name]
    spec = importlib.util.spec_from_file_location(mod_name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[mod_name] = module
    try:
        spec.loader.exec_module(module)
        checks = (("PARAMETERS", dict, "a mapping of parameter names to default values"),
                  ("build", Callable, "a function build(p) returning a Scenario"))
        for attr, kind, what in checks:
            if not isinstance(getattr(module, attr, None), kind):
                raise ScenarioError(f"'{attr}' must be {what}, got "
                                    f"{type(getattr(module, attr, None)).__name__}")
        if not all(isinstance(k, str) for k in module.PARAMETERS):
            raise ScenarioError("the keys of 'PARAMETERS' must be strings")
    except (Exception, SystemExit) as exc:
        del sys.modules[mod_name]
        raise user_error(exc, path, where) from None
    return module


def _like(default, value, key: str, where: str):
    """``value`` of scenario parameter ``key`` if it has the structure of its default: a number
    for a number (a whole number for an int; finite), true/false for a bool, a string for a
    string, a list of as many entries for a list (entry by entry), a mapping of known keys."""
    at = f"{where}: key 'parameters.{key}'"
    like = f"like its default {default!r}, got {value!r}"
    if default is None:
        return value
    if isinstance(default, (bool, np.bool_, str)):
        if type(value) is not type(default) and not (isinstance(default, np.bool_) and isinstance(value, bool)):
            raise ScenarioError(f"{at}: expected {'a string' if isinstance(default, str) else 'true/false'} {like}")
        return value
    if isinstance(default, (int, float, np.number)):
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)):
            raise ScenarioError(f"{at}: expected a number {like}")
        if not np.isfinite(value):
            raise ScenarioError(f"{at}: expected a finite number, got {value!r}")
        if isinstance(default, (int, np.integer)):
            if not float(value).is_integer():
                raise ScenarioError(f"{at}: expected an integer {like}")
            return int(value)
        return value
    if isinstance(default, (list, tuple, np.ndarray)):
        if isinstance(value, tuple):
            value = list(value)
        if not isinstance(value, list) or (len(default) and len(value) != len(default)):
            raise ScenarioError(f"{at}: expected a list of {len(default)} entries {like}")
        if not len(default):
            return value
        return [_like(d, v, f"{key}[{k}]", where) for k, (d, v) in enumerate(zip(default, value))]
    if isinstance(default, dict):
        if not isinstance(value, dict):
            raise ScenarioError(f"{at}: expected a mapping {like}")
        unknown = [k for k in value if k not in default]
        if unknown:
            raise ScenarioError(f"{at}: unknown entry '{unknown[0]}' (known: {', '.join(map(str, default))})")
        return default | {k: _like(default[k], v, f"{key}.{k}", where) for k, v in value.items()}
    if type(value) is not type(default):
        raise ScenarioError(f"{at}: expected a {type(default).__name__} {like}")
    return value


def resolve_parameters(defaults: dict, overrides: dict | None, *, where: str) -> dict:
    """Merge overrides into a scenario's PARAMETERS, each checked against its default's type and
    shape (:func:`_like`); errors name ``parameters.<key>``."""
    params = dict(defaults)
    for key, value in (overrides or {}).items():
        if key not in defaults:
            raise ScenarioError(f"{where}: key 'parameters.{key}': unknown scenario parameter "
                                f"'{key}' (known: {', '.join(sorted(defaults))})")
        params[key] = _like(defaults[key], value, key, where)
    return params


def _build(module, params: dict, path: Path) -> Scenario:
    """``module.build(params)``, checked to return a Scenario."""
    scenario = module.build(params)
    if not isinstance(scenario, Scenario):
        raise ScenarioError(f"build() returned {type(scenario).__name__}, not a Scenario "
                            "(end it with: return sc.build(x0=..., theta=...))")
    return scenario


def _culprits(module, params: dict, path: Path) -> list[str]:
    """The overridden parameters that make ``build`` fail: each one that fails on its own over
    the defaults, else all of them (their combination fails)."""
    defaults, changed = module.PARAMETERS, [k for k in params if params[k] != module.PARAMETERS[k]]
    alone = []
    for key in changed:
        try:
            _build(module, defaults | {key: params[key]}, path)
        except (Exception, SystemExit):  # noqa: BLE001 — any failure attributes the error to this key
            alone.append(key)
    return alone or changed


def _estimator_structure(estimator: Estimator, d: int) -> str:
    """What of an estimator its expressions depend on: its class and numbers, its prior (the
    initial state, a number outside the expressions) set to zero where it can be
    (:meth:`~.estimators.Estimator.with_initial`)."""
    try:
        estimator = estimator.with_initial(np.zeros(d))
    except NotImplementedError:
        pass
    numbers = sorted((k, np.asarray(v).tolist()) for k, v in vars(estimator).items())
    return f"{type(estimator).__module__}.{type(estimator).__qualname__}{numbers!r}"


#: Scenarios kept per :attr:`Scenario.structure` in this process (the least recently used
#: dropped beyond this many): :func:`load_scenario` returns, for a build of the same structure,
#: the first one's expressions with the new numbers (:meth:`Scenario.with_numbers`), so the
#: points of a sweep that differ only in numbers outside the expressions (x₀, θ*, priors,
#: constants) share every Function built from them (belief systems, problems, closed loops).
SHARED_SCENARIOS = 8
_shared = RecentCache(SHARED_SCENARIOS)              # structure → its first scenario
_functions = RecentCache(4 * SHARED_SCENARIOS)      # Scenario._function's


def _shared_form(scenario: Scenario) -> Scenario:
    """``scenario``, or the first scenario of its structure with its numbers."""
    first = _shared.setdefault(scenario.structure, scenario)
    return scenario if first is scenario else first.with_numbers(scenario.numbers())


def shared_scenario(numbers: ScenarioNumbers) -> Scenario | None:
    """The scenario of these numbers without building it, if this process has built one of
    their structure (:func:`load_scenario`), else None: a sweep point's scenario from the
    numbers its plan found (the build is a function of the parameters)."""
    first = _shared.get(numbers.structure)
    return None if first is None else first.with_numbers(numbers)


def load_scenario(name_or_path: str, overrides: dict | None = None, *,
                  where: str = "scenario") -> Scenario:
    """Build a scenario from its file with parameter overrides (validated). An error of the
    file's ``build`` names the file and line and, when overridden parameters cause it (it does
    not happen with the defaults), those ``parameters.<key>``."""
    path = scenario_file(name_or_path, where=f"{where}: key 'scenario'")
    module = scenario_module(name_or_path, where=f"{where}: key 'scenario'")
    params = resolve_parameters(module.PARAMETERS, overrides, where=where)
    try:
        scenario = _build(module, params, path)
    except (Exception, SystemExit) as exc:  # noqa: BLE001 — the user's code: reported with file and line
        keys = _culprits(module, params, path)
        at = f"{where}: key " + ", ".join(f"'parameters.{k}'" for k in keys) if keys else where
        raise user_error(exc, path, at) from None
    scenario.parameters = params
    scenario.source = str(name_or_path)
    if not scenario.description:
        scenario.description = (module.__doc__ or "").strip().split("\n")[0]
    return _shared_form(scenario)
