"""The typed runs of a results.json: one closed-loop trajectory per interaction model.

A :class:`Run` answers to the scenario's names: ``run.x["px"]`` (T+1,), ``run.u["human"]``
(T, mᵢ), ``run.estimate["autopilot"].mean`` / ``.cov``, ``run.stage_cost["human"]``,
``run.total_cost["human"]``; ``run.to_dict()`` is its block of results.json and
:meth:`Run.from_dict` reads one back (docs/results.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .named import Named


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
        """The names of a :class:`~intentdemo.model.scenario.Scenario`."""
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
        """player -> its columns of the joint control u."""
        out, start = {}, 0
        for name in self.players:
            out[name] = slice(start, start + len(self.controls[name]))
            start = out[name].stop
        return out


@dataclass
class Estimate:
    """One uncertain player's estimate over time: mean (T+1, d) by θ name, covariance or None."""

    mean: Named              #: (T+1, d), by θ name
    cov: np.ndarray | None   #: (T+1, d, d) for Gaussian beliefs, else None


@dataclass
class Run:
    """One closed-loop trajectory; arrays indexed by time step, and by name on their last axis."""

    model: str               #: the interaction model (active, passive, complete, …)
    t: np.ndarray            #: times (T+1,)
    x: Named                 #: states (T+1, n), by state name
    u: Named                 #: controls (T, M), by player name: (T, mᵢ)
    means: np.ndarray        #: the uncertain players' estimate means θ̂ (T+1, N_uncertain, d)
    covs: np.ndarray | None  #: their covariances (T+1, N_uncertain, d, d) for Gaussian beliefs
    theta_true: Named        #: θ*_t (T+1, d), by θ name
    stage_cost: Named        #: (T+1, N), by player: stage costs t < T, terminal cost at T
    action_time_s: np.ndarray  #: (T,) wall time to produce player 1's action
    solve_time_s: float      #: wall time of the solves before the loop (the demonstration's)
    labels: Labels           #: the names the arrays answer to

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


def schedule_segments(theta_true: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) step ranges on which θ*_t is constant."""
    theta = np.asarray(theta_true).reshape(len(theta_true), -1)
    changes = [0] + (np.flatnonzero(np.any(theta[1:] != theta[:-1], axis=1)) + 1).tolist() \
        + [len(theta_true)]
    return list(zip(changes[:-1], changes[1:]))
