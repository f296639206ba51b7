"""The learners' policy family πʲ(x; θ̂): where it is expanded (``solver.game.expansion``).

An uncertain player j acts on its estimate, uʲ = πʲ_t(x; θ̂ʲ), and predicts player 1's action by
π¹_t(x; θ) in its likelihood; both rows come from one family of the joint law u(x; θ). A family
is K equilibria ("nodes") of the complete-information game, solved at θ_1 < … < θ_K from the same
x₀, each an affine law over x̃ = (x, θ) whose θ-columns are −K_t (the node's θ-gain,
``solver.game.theta_gain``). At node k the law at state x is a_k(x) = ū^k_t − Pˣ^k_t (x − x̄^k_t)
and its θ-slope s_k = K^k_t. Then

* K = 1: π(x; θ̂) = a_1(x) + s_1 (θ̂ − θ_1), the first-order expansion (the paper's, with θ_1 = θ*);
* K ≥ 2 (d = 1): the cubic Hermite interpolant of (a_k, s_k) between neighbouring nodes,
  π = h₀₀(τ) a_k + h₁₀(τ) Δ s_k + h₀₁(τ) a_{k+1} + h₁₁(τ) Δ s_{k+1}, τ = (θ̂ − θ_k)/Δ, Δ = θ_{k+1} − θ_k,
  and the first-order expansion of the end node beyond the ends: C¹ in θ̂ and exact at the nodes.

Expansions: ``truth`` — one node at θ* (the paper's; it leaks θ* into the learners' model);
``prior`` — one node at each learner's prior mean; ``grid`` — K = ``grid_nodes`` nodes spanning
the learners' priors (mean ± ``grid_sigmas``·σ₀, union over learners, or ``grid_range``), solved
from the node nearest the priors' mean outwards, each warm-started from its neighbour. The grid
needs a one-dimensional θ (tensor grids are not implemented). Every node is an equilibrium of
the structure the learners assume (``solver.game.learners_information``, default the one
played); where that is not the one played, ``truth`` too is a family of its own: one node, the
learners' equilibrium at θ*.

The per-step data of a family is its nodes' :meth:`AffinePolicy.flat` rows side by side, so the
family's expression is a CasADi function of (x, θ̂, p_t) that the belief system, its demonstration
problem (iLQR, the NLP) and the simulation all evaluate.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from ..io.errors import ConfigError, SolverError
from ..solvers.policy import AffinePolicy
from .equilibrium import game_problem, solve_game


def node_width(n: int, d: int, m: int) -> int:
    """Length of one node's per-step data [vec P, ū, x̃̄] for x of size n, θ of size d, u of size m."""
    return m * (n + d) + m + n + d


def family_expression(x: ca.SX, theta: ca.SX, p: ca.SX, K: int, m: int) -> ca.SX:
    """The joint law u(x; θ) of a K-node family with per-step data ``p`` (see the module doc)."""
    n, d = x.numel(), theta.numel()
    nt, w = n + d, node_width(n, d, m)
    laws, slopes, nodes = [], [], []
    for k in range(K):
        block = p[k * w:(k + 1) * w]
        P, u_ref, x_ref = ca.reshape(block[:m * nt], m, nt), block[m * nt:m * nt + m], block[m * nt + m:]
        laws.append(u_ref - P[:, :n] @ (x - x_ref[:n]))
        slopes.append(-P[:, n:])
        nodes.append(x_ref[n:])
    first = laws[0] + slopes[0] @ (theta - nodes[0])
    if K == 1:
        return first
    if d != 1:
        raise ConfigError(f"a {K}-node policy family needs a one-dimensional θ (got d = {d})")
    th, out = theta[0], laws[-1] + slopes[-1] @ (theta - nodes[-1])
    for k in reversed(range(K - 1)):
        h = nodes[k + 1][0] - nodes[k][0]
        s = (th - nodes[k][0]) / h
        h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, 3 * s**2 - 2 * s**3, s**3 - s**2
        hermite = h00 * laws[k] + h10 * h * slopes[k] + h01 * laws[k + 1] + h11 * h * slopes[k + 1]
        out = ca.if_else(th < nodes[k + 1][0], hermite, out)
    return ca.if_else(th < nodes[0][0], first, out)


@dataclass
class PolicyFamily:
    """K equilibria of the game (nodes, θ ascending) and the joint law u(x; θ̂) they define."""

    nodes: list[AffinePolicy]   # each over x̃ = (x, θ), θ-columns −K (the node's θ-gain)
    n: int                      # size of the physical state x

    @property
    def size(self) -> int:
        return len(self.nodes)

    @property
    def thetas(self) -> np.ndarray:
        """The nodes' θ_k, shape (K, d)."""
        return np.array([p.x_ref[0, self.n:] for p in self.nodes])

    def flat(self) -> np.ndarray:
        """Per-step data: the nodes' :meth:`AffinePolicy.flat` side by side, (T, K·width)."""
        return np.hstack([p.flat() for p in self.nodes])

    @cached_property
    def function(self) -> ca.Function:
        """(x, θ̂, p_t) → u, the joint law."""
        m, nt = self.nodes[0].u_ref.shape[1], self.nodes[0].x_ref.shape[1]
        x, theta = ca.SX.sym("x", self.n), ca.SX.sym("theta", nt - self.n)
        p = ca.SX.sym("p", self.size * node_width(self.n, nt - self.n, m))
        return ca.Function("family", [x, theta, p], [family_expression(x, theta, p, self.size, m)])

    def __call__(self, t: int, x, theta) -> np.ndarray:
        """u_t(x; θ̂) of every player."""
        return np.asarray(self.function(x, theta, self.flat()[t])).ravel()


def prior_mean(scenario, j: int) -> np.ndarray:
    """Uncertain player j's prior mean θ̂ʲ₀."""
    est, d = scenario.players[j].estimator, scenario.d
    return np.asarray(ca.evalf(est.mean(ca.DM(est.initial_state(d)), d))).ravel()


def grid_thetas(scenario, uncertain: list[int], options, where: str = "config") -> np.ndarray:
    """The grid's θ-nodes (K, 1): ``grid_range``, or the union of the priors' mean ± grid_sigmas·σ₀."""
    if scenario.d != 1:
        raise ConfigError(f"{where}: key 'solver.game.expansion': grid needs a one-dimensional θ; "
                          f"scenario '{scenario.name}' has d = {scenario.d} (use truth or prior)")
    if options.grid_range:
        lo, hi = options.grid_range
    else:
        lo, hi = np.inf, -np.inf
        for j in uncertain:
            est = scenario.players[j].estimator
            b0 = ca.DM(est.initial_state(scenario.d))
            cov = est.covariance(b0, scenario.d)
            if cov is None:
                raise ConfigError(f"{where}: key 'solver.game.grid_range': player "
                                  f"'{scenario.players[j].name}' keeps a point estimate (no prior "
                                  "σ₀): set the grid's [lo, hi]")
            mu, sigma = prior_mean(scenario, j)[0], float(np.sqrt(np.asarray(ca.evalf(cov))[0, 0]))
            lo, hi = min(lo, mu - options.grid_sigmas * sigma), max(hi, mu + options.grid_sigmas * sigma)
    return np.linspace(lo, hi, options.grid_nodes)[:, None]


def learner_families(scenario, options, problem=None, where: str = "config", theta=None):
    """Each uncertain player's family for ``options.expansion`` (a list in the order of the
    uncertain players; None for ``truth``: the learners use the game solved at θ*). Every node is
    solved from the scenario's x₀ with ``options`` (iLQGames settings and θ-gain) in the
    learners' information structure (``learners_information``). Where that is not the one played
    (``options.mismatched``), ``truth`` is a family of its own too: one node at θ* (``theta``,
    default the scenario's), the learners' equilibrium there."""
    uncertain = [j for j, p in enumerate(scenario.players) if p.uncertain]
    if options.expansion == "truth" and not options.mismatched:
        return None
    if not uncertain:
        return []
    problem = problem or game_problem(scenario)
    options = options.for_learners()

    key = "learners_information" if options.expansion == "truth" else "expansion"

    def solve(theta, init):
        game = solve_game(scenario, theta=theta, options=options, problem=problem, init=init)
        if not game.result.converged:
            raise SolverError(f"{where}: key 'solver.game.{key}': the {options.information} game "
                              f"at the expansion node θ = {np.round(theta, 6).tolist()} did not "
                              f"converge ({game.result.reason})")
        return game

    if options.expansion == "truth":
        theta = scenario.theta_true if theta is None else np.asarray(theta, float).ravel()
        return [PolicyFamily([solve(theta, None).policy], scenario.n)] * len(uncertain)
    if options.expansion == "prior":
        solved = {}
        for j in uncertain:
            key = tuple(prior_mean(scenario, j))
            if key not in solved:
                solved[key] = PolicyFamily([solve(np.array(key), None).policy], scenario.n)
        return [solved[tuple(prior_mean(scenario, j))] for j in uncertain]
    thetas = grid_thetas(scenario, uncertain, options, where)
    centre = np.mean([prior_mean(scenario, j) for j in uncertain], axis=0)
    first = int(np.argmin(np.abs(thetas[:, 0] - centre[0])))
    games = {first: solve(thetas[first], None)}
    for k in list(range(first + 1, len(thetas))) + list(range(first - 1, -1, -1)):
        games[k] = solve(thetas[k], games[k - 1 if k > first else k + 1].result)
    family = PolicyFamily([games[k].policy for k in range(len(thetas))], scenario.n)
    return [family] * len(uncertain)
