"""Closed-loop simulation of an interaction model (:mod:`.models`) on one scenario.

* ``active``   — Algorithm 1: player 1 plays the teaching law π̄¹_t(z) with z = (x, b, θ*_t);
* ``passive``  — player 1 plays its complete-information FNE policy π¹_t(x; θ*_t);
* ``complete`` — every player plays πⁱ_t(x; θ*_t) (everybody knows θ*);
* any other registered model: its own combination of these choices.

Uncertain players that are not informed play πʲ_t(x; mean(bʲ)) and, if they learn, update bʲ
from player 1's *executed* action; informed ones play πʲ_t(x; θ*_t). πʲ is player j's
policy family (``families``, see :mod:`.family`; default the game policy, expanded at θ*), the
same one the demonstration problem plans against. θ*_t may follow a piecewise-constant schedule: it enters
player 1's laws (π̄¹ through the θ* slot of z) and every player's evaluated cost, without any
re-solve. Optional Gaussian actuation noise is added to each player's executed controls.

The teaching law is any callable (t, z) -> u¹: iLQR's affine law, a TV-LQR about the NLP's
plan (:func:`.solvers.nlp.feedback_policy`) or receding-horizon NLP re-solves
(:class:`.solvers.nlp.RecedingHorizon`); ``action_time_s`` records each call's wall time.

A :class:`Run` answers to the scenario's names: ``run.x["px"]`` (T+1,), ``run.u["human"]``
(T, mᵢ), ``run.estimate["autopilot"].mean`` / ``.cov``, ``run.stage_cost["human"]``,
``run.total_cost["human"]``; ``run.to_dict()`` is its block of results.json.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..games.belief_system import BeliefSystem
from ..io.errors import SolverError
from ..model.interaction import interaction_model
from ..io.named import Named
from ..solvers.policy import AffinePolicy
from ..solvers.compiled import Evaluator


@dataclass(frozen=True)
class Labels:
    """The names a run's arrays answer to (from the scenario or from results.json's scenario block)."""

    states: list[str]                #: x's components
    thetas: list[str]                #: θ's components
    players: list[str]               #: player 1 first
    controls: dict[str, list[str]]   #: player -> its control names (u's column blocks, in order)
    uncertain: list[str]             #: the players with an estimate, in order

    @classmethod
    def of(cls, scenario) -> "Labels":
        return cls(list(scenario.state_names), list(scenario.theta_names),
                   [p.name for p in scenario.players],
                   {p.name: list(p.control_names) for p in scenario.players},
                   [p.name for p in scenario.players if p.uncertain])

    @classmethod
    def from_dict(cls, block: dict) -> "Labels":
        """From the ``scenario`` block of a results.json."""
        return cls(block["state_names"], block["theta_names"], block["players"],
                   block["controls"], block["uncertain_players"])

    def control_slices(self) -> dict[str, slice]:
        out, start = {}, 0
        for name in self.players:
            out[name] = slice(start, start + len(self.controls[name]))
            start = out[name].stop
        return out


@dataclass
class Estimate:
    """One uncertain player's estimate over time: mean (T+1, d) by θ name, covariance or None."""

    mean: Named
    cov: np.ndarray | None   # (T+1, d, d) for Gaussian beliefs


@dataclass
class Run:
    """One closed-loop trajectory; arrays indexed by time step, and by name on their last axis."""

    model: str
    t: np.ndarray            # (T+1,)
    x: Named                 # (T+1, n), by state name
    u: Named                 # (T, M), by player name: (T, mᵢ)
    means: np.ndarray        # (T+1, N_uncertain, d)
    covs: np.ndarray | None  # (T+1, N_uncertain, d, d) for Gaussian beliefs
    theta_true: Named        # (T+1, d), by θ name
    stage_cost: Named        # (T+1, N), by player: stage costs t < T, terminal cost at T
    action_time_s: np.ndarray  # (T,) wall time to produce player 1's action
    solve_time_s: float
    labels: Labels

    def __post_init__(self):
        lab = self.labels
        self.x = Named(self.x, lab.states)
        self.u = Named(self.u, lab.control_slices())
        self.theta_true = Named(self.theta_true, lab.thetas)
        self.stage_cost = Named(self.stage_cost, lab.players)

    @property
    def total_cost(self) -> Named:
        """Σ_t of every player's stage costs and its terminal cost, (N,) by player (each column
        summed as one contiguous vector, so the sum does not depend on the memory layout)."""
        return Named([np.ascontiguousarray(self.stage_cost[name]).sum() for name in
                      self.labels.players], self.labels.players)

    @property
    def estimate(self) -> dict[str, Estimate]:
        """Every uncertain player's estimate (θ* itself, with no covariance, under complete)."""
        return {name: Estimate(Named(self.means[:, k, :], self.labels.thetas),
                               None if self.covs is None else self.covs[:, k])
                for k, name in enumerate(self.labels.uncertain)}

    def to_dict(self) -> dict:
        """The run's block of results.json (docs/results.md)."""
        players = self.labels.players
        return {
            "t": self.t.tolist(),
            "x": self.x.tolist(),
            "u": {name: self.u[name].tolist() for name in players},
            "estimate": {name: {"mean": e.mean.tolist(),
                                "cov": None if e.cov is None else e.cov.tolist()}
                         for name, e in self.estimate.items()},
            "theta_true": self.theta_true.tolist(),
            "stage_cost": {name: self.stage_cost[name].tolist() for name in players},
            "total_cost": {name: float(self.total_cost[name]) for name in players},
            "solve_time_s": self.solve_time_s,
            "action_time_s": self.action_time_s.tolist(),
        }

    @classmethod
    def from_dict(cls, model: str, data: dict, labels: Labels) -> "Run":
        """The run of a results.json block (inverse of :meth:`to_dict`)."""
        T1, d = len(data["t"]), len(labels.thetas)
        est = [data["estimate"][name] for name in labels.uncertain]
        means = np.stack([np.asarray(e["mean"], float) for e in est], axis=1) if est \
            else np.zeros((T1, 0, d))
        covs = None if all(e["cov"] is None for e in est) else \
            np.stack([np.asarray(e["cov"], float) for e in est], axis=1)
        return cls(model, np.asarray(data["t"], float), np.asarray(data["x"], float),
                   np.hstack([np.asarray(data["u"][p], float) for p in labels.players]),
                   means, covs, np.asarray(data["theta_true"], float),
                   np.column_stack([data["stage_cost"][p] for p in labels.players]),
                   np.asarray(data["action_time_s"], float), data["solve_time_s"], labels)


def simulate(model: str, system: BeliefSystem, game_policy: AffinePolicy,
             theta_schedule: np.ndarray, *,
             teaching: AffinePolicy | Callable[[int, np.ndarray], np.ndarray] | None = None,
             noise_sigma: np.ndarray | None = None, rng: np.random.Generator | None = None,
             x0: np.ndarray | None = None, beliefs0: list | None = None,
             solve_time_s: float = 0.0, families: list | None = None,
             learners: tuple[BeliefSystem, list | None] | None = None) -> Run:
    """Run ``model`` for T steps; ``theta_schedule`` is θ*_t for t = 0..T, shape (T+1, d);
    ``families``: the uncertain players' policy families (as the belief system was built).

    ``learners`` = (belief system, families) of the simulated learners when their true estimate
    dynamics differ from the demonstrator's model ``system`` (the ``learners:`` key): the learners
    act and update with theirs, and player 1's teaching law sees the beliefs the demonstrator
    tracks with its model from the same executed play. A teaching law with an ``observe(t, x, u)``
    method is told every executed step (a demonstrator that learns from the play)."""
    how = interaction_model(model)
    if how.teaches and teaching is None:
        raise ValueError(f"the {model} model needs the teaching law π̄¹ (run the demonstration solve)")
    sc = system.scenario
    T, n, d, N = sc.horizon, sc.n, sc.d, len(sc.players)
    slices = sc.control_slices()
    laws = [game_policy.rows(sl) for sl in slices]
    data = system.parameters(game_policy, families)
    truth, truth_data = system, data
    if learners is not None:
        truth = learners[0]
        truth_data = truth.parameters(game_policy, learners[1])
    rng = rng or np.random.default_rng(0)
    sigma = np.zeros(N) if noise_sigma is None else np.asarray(noise_sigma, float)
    theta_star_slot = slice(system.nz - d, system.nz)
    calls = StepCalls(truth)
    model_calls = StepCalls(system) if learners is not None else None
    z = truth.z0(x0, theta_schedule[0], beliefs0)
    z_model = system.z0(x0, theta_schedule[0]) if learners is not None else None
    Z = np.zeros((T + 1, system.nz))
    U = np.zeros((T, sum(sc.control_sizes)))
    times = np.zeros(T)
    for t in range(T + 1):
        z[theta_star_slot] = theta_schedule[t]
        Z[t] = z
        if t == T:
            break
        if z_model is not None:
            z_model[theta_star_slot] = theta_schedule[t]
        x, theta = z[:n], theta_schedule[t]
        means = calls.estimates(z)
        start = time.perf_counter()
        u1 = how.player1(t, z if z_model is None else z_model, x, theta, teaching, laws[0])
        times[t] = time.perf_counter() - start
        estimates = how.acted_on(theta, means)
        acts = dict(zip(truth.uncertain, calls.learner_actions(x, estimates, truth_data[t])))
        u = np.concatenate([u1] + [acts[i] if i in acts
                                   else laws[i](t, np.concatenate([x, theta])) for i in range(1, N)])
        for i, sl in enumerate(slices):
            if sigma[i] > 0:
                u[sl] += sigma[i] * rng.standard_normal(sl.stop - sl.start)
        if not np.all(np.isfinite(u)):
            raise SolverError(f"{model}: non-finite control at step t = {t}")
        U[t] = u
        if hasattr(teaching, "observe") and how.teaches:
            teaching.observe(t, x, u)
        beliefs = z[n:truth.nz - d].copy()
        z = calls.observe(z, u, truth_data[t])
        if not how.learns:                      # the learners' beliefs stay where they were
            z[n:truth.nz - d] = beliefs
        if z_model is not None:
            z_model = model_calls.observe(z_model, u, data[t])
        if not np.all(np.isfinite(z)):
            raise SolverError(f"{model}: non-finite state or belief at step t = {t + 1}")
    if how.informed:          # the uncertain players know θ*: the estimate is θ*, no uncertainty
        means, covs = np.repeat(theta_schedule[:, None, :], len(truth.uncertain), axis=1), None
    else:
        means, covs = belief_moments(truth, Z)
    c, c_T = sc.cost_functions()
    stage = np.asarray(c.map(T)(Z[:T, :n].T, U.T, theta_schedule[:T].T)).T
    term = np.asarray(c_T(Z[T, :n], theta_schedule[T])).T
    return Run(model, np.arange(T + 1) * sc.dt, Z[:, :n].copy(), U, means, covs,
               np.asarray(theta_schedule, float).copy(), np.vstack([stage, term]), times, solve_time_s,
               Labels.of(sc))


class StepCalls:
    """A belief system's per-step Functions (``estimates``, ``learner_actions``, ``observe``)
    evaluated on numpy buffers bound once (:class:`.solvers.compiled.Evaluator`): no numpy ↔ DM
    conversion per call, the same evaluation (bit for bit) as calling the Functions. Each method
    copies its arguments in and returns fresh arrays."""

    def __init__(self, system: BeliefSystem):
        sc = system.scenario
        n, d, Nu = sc.n, sc.d, len(system.uncertain)
        self.z, self.u = np.zeros(system.nz), np.zeros(sum(sc.control_sizes))
        self.x, self.p = np.zeros(n), np.zeros(system.n_p)
        self.theta_hat = np.zeros((Nu, d))   # the CasADi matrix d × N_u (columns: players)
        self.means, self.z_next = np.zeros((Nu, d)), np.zeros(system.nz)
        self.actions = [np.zeros(sc.control_sizes[j]) for j in system.uncertain]
        covs = np.zeros(system.estimates.nnz_out(1))
        self._estimates = Evaluator(system.estimates).bind([self.z], [self.means, covs])
        self._actions = Evaluator(system.learner_actions).bind([self.x, self.theta_hat, self.p],
                                                               self.actions)
        self._observe = Evaluator(system.observe).bind([self.z, self.u, self.p], [self.z_next])

    def estimates(self, z: np.ndarray) -> np.ndarray:
        """Every uncertain player's estimate mean at z, d × N_u."""
        self.z[:] = z
        self._estimates()
        return self.means.T.copy()

    def learner_actions(self, x: np.ndarray, theta_hat: np.ndarray, p: np.ndarray) -> list:
        """πʲ_t(x; θ̂ʲ) of every uncertain player (θ̂: d × N_u)."""
        self.x[:], self.theta_hat[:], self.p[:] = x, theta_hat.T, p
        self._actions()
        return [a.copy() for a in self.actions]

    def observe(self, z: np.ndarray, u: np.ndarray, p: np.ndarray) -> np.ndarray:
        """z⁺ after the executed controls u."""
        self.z[:], self.u[:], self.p[:] = z, u, p
        self._observe()
        return self.z_next.copy()


def belief_moments(system: BeliefSystem, Z: np.ndarray):
    """Every uncertain player's estimate mean (T+1, N_u, d) and covariance ((T+1, N_u, d, d), or
    None without Gaussian beliefs) along the belief-system states Z."""
    d, Nu = system.scenario.d, len(system.uncertain)
    M, C = system.estimates.map(Z.shape[0])(Z.T)
    means = np.asarray(M).reshape(d, Z.shape[0], Nu).transpose(1, 2, 0)
    gaussian = [system.scenario.players[j].estimator.covariance(system.beliefs[k], d) is not None
                for k, j in enumerate(system.uncertain)]
    if not any(gaussian):
        return means, None
    covs = np.asarray(C).reshape(d, Z.shape[0], Nu, d).transpose(1, 2, 0, 3)
    return means, covs
