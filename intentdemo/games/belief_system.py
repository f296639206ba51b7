"""The augmented belief system of player 1's demonstration problem (paper eq. (1)).

State z = (x, b², …, bᴺ, θ*): the physical state, every uncertain player's belief vector
(θ̂ʲ for a point estimate, (μʲ, vec Σʲ) for a Gaussian) and the constant true intent θ*, so the
teaching law π̄¹_t(x, θ̂; θ*) is a feedback law in θ* too. The per-step data p_t are the game
policy's (see :meth:`AffinePolicy.flat`), followed, when ``family_shape`` is set, by each
uncertain player's policy family (its nodes per θ-axis) (:mod:`.family`, ``solver.game.expansion``); without
it the learners' family is the game policy itself (one node at θ*, the paper's):

    uʲ = πʲ_t(x; mean(bʲ))           uncertain players act on their estimate (their family),
    uᵏ = πᵏ_t(x; θ*)                  other certain players (if any) on θ* (the game policy),
    x⁺ = f(x, u¹, u²…uᴺ),  bʲ⁺ = gʲ(bʲ, x, u¹) with player j's family's π¹_t(x; ·) as likelihood,
    c̄_t = ρ1·c¹(x, u; θ*) + ρ2·Σⱼ ‖mean(bʲ) − θ*‖²,   c̄_T = ρ1·c¹_T(x; θ*) + ρ2·Σⱼ ‖mean(bʲ_T) − θ*‖².

Player 1's hard constraints (``sc.constraint``: those shared by every player and those private to
it) hold in z-space with the others playing their laws, g(x, u¹, π²…, θ*) ≤ 0
(:attr:`BeliefSystem.constraints`): its demonstration problem is solved subject to them (iLQR by
the augmented Lagrangian, the NLP as constraints), so a demonstration never buys information by
breaking one.

For an LQ game with the gradient-MLE estimator this system is linear and c̄ quadratic, so the
demonstration problem is an exact LQR. ρ1, ρ2 and the scenario's constants are the constants κ
of the demonstration problem (:class:`~intentdemo.solvers.problem.ILQProblem`): systems differing only in
them share its maps.
"""

from __future__ import annotations

import copy
import math
from functools import cached_property

import casadi as ca
import numpy as np

from .family import family_expression, mixed_subsets, node_width
from ..model.scenario import Scenario
from ..solvers.compiled import jit_default
from ..io.constraint import Constraint
from ..io.resources import RecentCache
from ..solvers.nlp import PathConstraint, TerminalConstraint
from ..solvers.problem import ILQProblem


class BeliefSystem:
    """Builds z, F_t(z, u¹; p_t), c̄_t and the closed-loop maps for one scenario and (ρ1, ρ2)."""

    def __init__(self, scenario: Scenario, rho1: float, rho2: float, jit: bool | None = None,
                 family_shape: tuple[int, ...] | None = None, fast_math: bool = False):
        self.scenario, self.rho1, self.rho2 = scenario, float(rho1), float(rho2)
        self.jit = jit_default() if jit is None else jit
        self.fast_math = fast_math
        self.family_shape = None if family_shape is None else tuple(family_shape)
        sc = scenario
        n, d, M = sc.n, sc.d, sum(sc.control_sizes)
        w = node_width(n, d, M)
        self.uncertain = [i for i, p in enumerate(sc.players) if p.uncertain]
        shape = self.family_shape or (1,)
        wf = math.prod(shape) * node_width(n, d, M, len(mixed_subsets(shape)))   # one family's
        self.n_p = w + (len(self.uncertain) * wf if family_shape else 0)
        self.p = ca.SX.sym("p", self.n_p)
        slices = sc.control_slices()

        def policy(i, x, theta, learner=None):
            """Player i's law at θ: the game's, or uncertain player ``learner``'s family's."""
            if learner is None or family_shape is None:
                return family_expression(x, theta, self.p[:w], 1, M)[slices[i]]
            start = w + self.uncertain.index(learner) * wf
            return family_expression(x, theta, self.p[start:start + wf], shape, M)[slices[i]]

        self._policy = policy
        self.x = ca.SX.sym("x", n)
        self.theta_star = ca.SX.sym("theta_star", d)
        self.beliefs = [ca.SX.sym(f"b_{sc.players[j].name}", sc.players[j].estimator.size(d))
                        for j in self.uncertain]
        self.z = ca.vertcat(self.x, *self.beliefs, self.theta_star)
        self.u1 = ca.SX.sym("u1", sc.control_sizes[0])
        self.rho = ca.SX.sym("rho", 2)      # (ρ1, ρ2): constants κ of the demonstration problem
        f = sc.dynamics_function(with_constants=True)
        c, c_T = sc.cost_functions(with_constants=True)
        k = sc.constants

        means = {j: sc.players[j].estimator.mean(b, d) for j, b in zip(self.uncertain, self.beliefs)}
        u_all = [self.u1] + [policy(i, self.x, means[i], learner=i) if i in means
                             else policy(i, self.x, self.theta_star) for i in range(1, len(sc.players))]
        u_all = ca.vertcat(*u_all)
        demo = sum((ca.sumsqr(mu - self.theta_star) for mu in means.values()), ca.SX(0))
        self.z_next = self._next(self.x, f(self.x, u_all, k), self.u1)
        self.stage_cost = self.rho[0] * c(self.x, u_all, self.theta_star, k)[0] + self.rho[1] * demo
        self.terminal_cost = self.rho[0] * c_T(self.x, self.theta_star, k)[0] + self.rho[1] * demo
        self._u_all = u_all
        mine = [c for c in sc.constraints if 0 in c.subject(len(sc.players))]
        #: player 1's hard constraints over (z, u¹, p), in the scenario's order
        self.constraints = tuple(
            Constraint(c.name, ca.Function("g", [sc.x, sc.u, sc.theta, k], [c.g])(
                self.x, u_all, self.theta_star, k), None, c.when, c.equality) for c in mine)

    def _next(self, x, x_next, u1):
        """z⁺ given x⁺ and the observed u¹ (beliefs update from the state x before the step)."""
        d = self.scenario.d
        b_next = [self.scenario.players[j].estimator.update(
            b, x, u1, lambda th, j=j: self._policy(0, x, th, learner=j), d)
            for j, b in zip(self.uncertain, self.beliefs)]
        return ca.vertcat(x_next, *b_next, self.theta_star)

    def policy(self, i: int, x, theta, learner: int | None = None):
        """πⁱ_t(x; θ) as an expression of x, θ and the policy data p (:attr:`p`): the game's law,
        or, with ``learner`` = j, uncertain player j's family (what j acts with, uⁱ for i = j, and
        predicts player 1 with, i = 0)."""
        return self._policy(i, x, theta, learner)

    def parameters(self, game_policy, families=None) -> np.ndarray:
        """p_t for t = 0..T−1, (T, n_p): the game policy's data and, when the system was built
        with ``family_shape``, every uncertain player's family (a list in their order)."""
        if (families is None) != (self.family_shape is None):
            raise ValueError(f"{self.scenario.name}: the belief system was built with family_shape = "
                             f"{self.family_shape}; pass {'no families' if self.family_shape is None else 'the families'}")
        blocks = [game_policy.flat()]
        for j, fam in zip(self.uncertain, families or []):
            if fam.shape != self.family_shape:
                raise ValueError(f"{self.scenario.name}: player {self.scenario.players[j].name}'s family "
                                 f"has nodes {fam.shape}, the belief system expects {self.family_shape}")
            blocks.append(fam.flat())
        return np.hstack(blocks)

    @cached_property
    def learner_actions(self) -> ca.Function:
        """(x, Θ̂ (d × N_u), p) → each uncertain player's control πʲ(x; θ̂ʲ), one output each."""
        d, Nu = self.scenario.d, len(self.uncertain)
        theta = ca.SX.sym("theta_hat", d, Nu)
        u = [self._policy(j, self.x, theta[:, k], learner=j) for k, j in enumerate(self.uncertain)]
        return ca.Function("learner_actions", [self.x, theta, self.p], [ca.densify(e) for e in u])

    # -- sizes and layout ----------------------------------------------------------------------------
    @property
    def nz(self) -> int:
        """The dimension of z."""
        return self.z.numel()

    def belief_slices(self) -> list[slice]:
        """Each uncertain player's belief block of z, in order."""
        out, start = [], self.scenario.n
        for b in self.beliefs:
            out.append(slice(start, start + b.numel()))
            start += b.numel()
        return out

    def z0(self, x0=None, theta_star=None, beliefs=None) -> np.ndarray:
        """z₀ = (x₀, b₀ of every uncertain player (their priors), θ*)."""
        sc = self.scenario
        x0 = sc.x0 if x0 is None else np.asarray(x0, float).ravel()
        theta = sc.theta_true if theta_star is None else np.asarray(theta_star, float).ravel()
        if beliefs is None:
            beliefs = [sc.players[j].estimator.initial_state(sc.d) for j in self.uncertain]
        return np.concatenate([x0, *beliefs, theta])

    @property
    def z_names(self) -> list[str]:
        """A label for every component of z (used in solver messages)."""
        sc, d = self.scenario, self.scenario.d
        names = list(sc.state_names)
        for j, b in zip(self.uncertain, self.beliefs):
            who = sc.players[j].name
            names += [f"{who}'s belief mean of {sc.theta_names[k]}" if k < d else f"{who}'s belief[{k}]"
                      for k in range(b.numel())]
        return names + [f"θ* {n}" for n in sc.theta_names]

    def nlp_constraints(self) -> dict:
        """Keyword arguments of :class:`DemonstrationNLP`: player 1's control bounds, the
        scenario's path constraints h(x, u; θ*) in z-space (u = (u¹, π²_t(z), …)), player 1's
        hard constraints (:attr:`constraints`: one row per component, −∞ < g ≤ 0 or g = 0; the
        terminal ones at z_T) and labels."""
        sc = self.scenario
        p1 = sc.players[0]
        bounds = sc.control_bounds.get(p1.name)
        h_xu = [(name, ca.Function(name, [sc.x, sc.u, sc.theta], [sc.fix_constants(expr)]), lo, hi)
                for name, expr, lo, hi in sc.path_constraints]
        path = [PathConstraint(name, ca.Function(name, [self.z, self.u1, self.p],
                                                 [h(self.x, self._u_all, self.theta_star)]), lo, hi)
                for name, h, lo, hi in h_xu]
        terminal = []
        for c in self.constraints:
            lower = 0.0 if c.equality else -np.inf
            for j in range(c.size):
                name = c.name if c.size == 1 else f"{c.name}[{j}]"
                if c.stage:
                    path.append(PathConstraint(name, ca.Function("g", [self.z, self.u1, self.p],
                                                                 [c.g[j]]), lower, 0.0))
                if c.terminal:
                    terminal.append(TerminalConstraint(name, ca.Function("g_T", [self.z], [c.g[j]]),
                                                       lower, 0.0))
        return dict(control_bounds=None if bounds is None else (bounds.lower, bounds.upper),
                    path_constraints=path, terminal_constraints=terminal, z_names=self.z_names,
                    u_names=[f"{p1.name}_{c}" for c in p1.control_names])

    def rebound(self, scenario: Scenario, rho1: float, rho2: float) -> BeliefSystem:
        """This system for ``scenario`` of the same :attr:`~.Scenario.structure` (sharing this
        one's symbols, :meth:`~.Scenario.with_numbers`) and (ρ1, ρ2): its expressions and
        Functions, the demonstration problem at the new constants κ; ``observe`` (whose
        dynamics have the constants' values written in) built again if those differ."""
        shared = ["problem", "estimates", "learner_actions"]
        same = np.array_equal(scenario.constant_values, self.scenario.constant_values)
        for name in shared + ["observe"] * same:
            getattr(self, name)                     # built once, here, for every copy
        out = copy.copy(self)
        out.scenario, out.rho1, out.rho2 = scenario, float(rho1), float(rho2)
        out.__dict__["problem"] = self.problem.with_constant_values(
            [out.rho1, out.rho2, *scenario.constant_values])
        if not same:
            out.__dict__.pop("observe", None)
        return out

    # -- compiled maps ------------------------------------------------------------------------------
    @cached_property
    def problem(self) -> ILQProblem:
        """Player 1's demonstration problem: z⁺ = F_t(z, u¹; p_t), cost Σ c̄_t + c̄_T, with
        constants κ = (ρ1, ρ2, the scenario's constants), subject to :attr:`constraints`."""
        return ILQProblem(self.z, self.u1, self.p, self.z_next, [self.stage_cost],
                          [self.terminal_cost], [self.u1.numel()], self.scenario.horizon,
                          name=f"{self.scenario.name}_demo", jit=self.jit,
                          fast_math=self.fast_math,
                          constants=ca.vertcat(self.rho, self.scenario.constants),
                          constant_values=[self.rho1, self.rho2, *self.scenario.constant_values],
                          constraints=self.constraints)

    @cached_property
    def observe(self) -> ca.Function:
        """Closed-loop step with executed controls: (z, u_all, p) -> z⁺ (beliefs see u¹).
        Like ``estimates`` and ``learner_actions``, dense outputs (bound to numpy in simulate)."""
        u = ca.SX.sym("u", sum(self.scenario.control_sizes))
        f = self.scenario.dynamics_function()
        z_next = self._next(self.x, f(self.x, u), u[:self.u1.numel()])
        return ca.Function("observe", [self.z, u, self.p], [ca.densify(z_next)])

    @cached_property
    def estimates(self) -> ca.Function:
        """z -> (means (d × N_u), covariances (d × d·N_u) or zeros for point estimates)."""
        sc, d = self.scenario, self.scenario.d
        means, covs = [], []
        for j, b in zip(self.uncertain, self.beliefs):
            est = sc.players[j].estimator
            means.append(est.mean(b, d))
            cov = est.covariance(b, d)
            covs.append(ca.SX.zeros(d, d) if cov is None else cov)
        return ca.Function("estimates", [self.z], [ca.densify(ca.horzcat(*means)),
                                                   ca.densify(ca.horzcat(*covs))])

    def moments(self, Z: np.ndarray):
        """Every uncertain player's estimate mean (T+1, N_u, d) and covariance ((T+1, N_u, d, d),
        or None without Gaussian beliefs) along the belief-system states Z (T+1, nz)."""
        d = self.scenario.d
        M, C = self.estimates.map(Z.shape[0])(Z.T)
        means = np.asarray(M).reshape(d, Z.shape[0], len(self.uncertain)).transpose(1, 2, 0)
        gaussian = [self.scenario.players[j].estimator.covariance(self.beliefs[k], d) is not None
                    for k, j in enumerate(self.uncertain)]
        if not any(gaussian):
            return means, None
        covs = np.asarray(C).reshape(d, Z.shape[0], len(self.uncertain), d).transpose(1, 2, 0, 3)
        return means, covs


#: Belief systems kept per (scenario structure, family size, compile flags) in this process (the
#: least recently used dropped beyond this many; see :func:`shared_belief_system`).
SHARED_SYSTEMS = 8
_systems = RecentCache(SHARED_SYSTEMS)


def shared_belief_system(scenario: Scenario, rho1: float, rho2: float, jit=None,
                         family_shape: tuple[int, ...] | None = None,
                         fast_math: bool = False) -> BeliefSystem:
    """``BeliefSystem(scenario, rho1, rho2, …)``, built once per scenario structure
    (:attr:`~.Scenario.structure`; scenarios of one structure share their symbols,
    :func:`~.model.scenario.load_scenario`): a later scenario of that structure gets the first
    system :meth:`~BeliefSystem.rebound` to its numbers and (ρ1, ρ2), so a sweep's points build
    its expressions and Functions once."""
    jit = jit_default() if jit is None else jit
    family_shape = None if family_shape is None else tuple(family_shape)
    key = (scenario.structure, family_shape, jit, fast_math)
    first = _systems.get(key)
    if first is None or first.scenario.x is not scenario.x:     # (not its symbols: its own)
        system = BeliefSystem(scenario, rho1, rho2, jit=jit, family_shape=family_shape,
                              fast_math=fast_math)
        _systems.put(key, system)
        return system
    with _systems.lock:
        return first.rebound(scenario, rho1, rho2)
