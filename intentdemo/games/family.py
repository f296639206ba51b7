"""The learners' policy family πʲ(x; θ̂): where it is expanded (``solver.game.expansion``).

An uncertain player j acts on its estimate, uʲ = πʲ_t(x; θ̂ʲ), and predicts player 1's action by
π¹_t(x; θ) in its likelihood; both rows come from one family of the joint law u(x; θ). A family
is K equilibria ("nodes") of the complete-information game, solved at θ_1, …, θ_K from the same
x₀, each an affine law over x̃ = (x, θ) whose θ-columns are −K_t (the node's θ-gain,
``solver.game.theta_gain``). At node k the law at state x is a_k(x) = ū^k_t − Pˣ^k_t (x − x̄^k_t)
and its θ-slope s_k = K^k_t (m × d). Then

* K = 1: π(x; θ̂) = a_1(x) + s_1 (θ̂ − θ_1), the first-order expansion (the paper's, with θ_1 = θ*);
* a grid (K ≥ 2 nodes per axis, the tensor product of the knots θ_{a,1} < … < θ_{a,K_a} of every
  component a): the tensor-product cubic Hermite interpolant. In one dimension, between
  neighbouring knots,
  π = h₀₀(τ) a_k + h₁₀(τ) Δ s_k + h₀₁(τ) a_{k+1} + h₁₁(τ) Δ s_{k+1}, τ = (θ̂ − θ_k)/Δ, Δ = θ_{k+1} − θ_k,
  and the first-order expansion of the end node beyond the ends; in d dimensions the same along
  θ_1 of the interpolants along θ_2, …, θ_d of the values and of the θ_1-slopes, and so on, which
  needs at every node the mixed derivatives ∂^|S|π/∂θ_S of every set S of two or more axes:
  they are central differences (one-sided at the ends) of the exact slopes across the grid,
  symmetrised over the axes of S. The family is C¹ in θ̂ and exact at its nodes (values and
  slopes); the mixed derivatives only set how it bends inside a cell.

Expansions: ``truth`` — one node at θ* (the paper's; it leaks θ* into the learners' model);
``prior`` — one node at each learner's prior mean; ``grid`` — ``grid_nodes`` knots per component
spanning the learners' priors (mean ± ``grid_sigmas``·σ₀ per component, union over learners, or
``grid_range``), solved along a tree through the grid from the node nearest the priors' mean
outwards, each node started from its parent's solution (:meth:`Grid.solve`). With
``grid_tolerance`` the axes are bisected until the family's action error, estimated at the new
knots against the games solved there, is below it (:func:`refine`). Every node is an equilibrium
of the structure the learners assume (``solver.game.learners_information``, default the one
played); where that is not the one played, ``truth`` too is a family of its own: one node, the
learners' equilibrium at θ*.

The per-step data of a family is its nodes' :meth:`AffinePolicy.flat` rows, each followed by its
mixed derivatives, side by side, so the family's expression is a CasADi function of (x, θ̂, p_t)
that the belief system, its demonstration problem (iLQR, the NLP) and the simulation all evaluate.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field
from functools import cached_property

import casadi as ca
import numpy as np

from ..io.errors import ConfigError, SolverError
from ..solvers.policy import AffinePolicy
from .equilibrium import game_problem, game_solution, solve_game
from .sensitivity import fixed_point_problem


def mixed_subsets(shape: tuple[int, ...]) -> list[tuple[int, ...]]:
    """The sets S of θ-axes (|S| ≥ 2, ascending) whose mixed derivatives a grid of ``shape``
    (nodes per axis) carries at every node; none for one node."""
    if math.prod(shape) == 1:
        return []
    return [S for r in range(2, len(shape) + 1) for S in itertools.combinations(range(len(shape)), r)]


def node_width(n: int, d: int, m: int, mixed: int = 0) -> int:
    """Length of one node's per-step data [vec P, ū, x̃̄, the ``mixed`` mixed derivatives (m each)]
    for x of size n, θ of size d, u of size m."""
    return m * (n + d) + m + n + d + mixed * m


def hermite_piece(th, t0, t1, v0, s0, v1, s1):
    """The cubic through (t0, v0) and (t1, v1) with slopes s0, s1, at ``th`` (any t0 ≠ t1: inside
    or beyond the interval): h₀₀(τ) v0 + h₁₀(τ) Δ s0 + h₀₁(τ) v1 + h₁₁(τ) Δ s1, τ = (th − t0)/Δ."""
    h = t1 - t0
    s = (th - t0) / h
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, 3 * s**2 - 2 * s**3, s**3 - s**2
    return h00 * v0 + h10 * h * s0 + h01 * v1 + h11 * h * s1


def hermite(th, knots: list, values: list, slopes: list):
    """The C¹ cubic Hermite interpolant in the scalar ``th`` of ``values`` and ``slopes`` (one
    expression each per knot, knots ascending), the first-order expansion of the end knot beyond
    the ends."""
    first = values[0] + slopes[0] * (th - knots[0])
    out = values[-1] + slopes[-1] * (th - knots[-1])
    for k in reversed(range(len(knots) - 1)):
        piece = hermite_piece(th, knots[k], knots[k + 1], values[k], slopes[k], values[k + 1], slopes[k + 1])
        out = ca.if_else(th < knots[k + 1], piece, out)
    return ca.if_else(th < knots[0], first, out)


def family_expression(x: ca.SX, theta: ca.SX, p: ca.SX, shape, m: int) -> ca.SX:
    """The joint law u(x; θ) of a family of ``shape`` (nodes per θ-axis, C order; an int: K
    nodes on the one axis) with per-step data ``p`` (see the module doc)."""
    n, d = x.numel(), theta.numel()
    shape = (shape,) if isinstance(shape, int) else tuple(shape)
    K, subsets = math.prod(shape), mixed_subsets(shape)
    nt, w = n + d, node_width(n, d, m, len(subsets))
    laws, slopes, nodes, mixed = [], [], [], []
    for k in range(K):
        block = p[k * w:(k + 1) * w]
        P, u_ref, x_ref = ca.reshape(block[:m * nt], m, nt), block[m * nt:m * nt + m], block[m * nt + m:m * nt + m + nt]
        laws.append(u_ref - P[:, :n] @ (x - x_ref[:n]))
        slopes.append(-P[:, n:])
        nodes.append(x_ref[n:])
        extra = block[m * nt + m + nt:]
        mixed.append({S: extra[i * m:(i + 1) * m] for i, S in enumerate(subsets)})
    if K == 1:
        return laws[0] + slopes[0] @ (theta - nodes[0])
    if len(shape) != d:
        raise ConfigError(f"a policy family of shape {shape} needs a {len(shape)}-dimensional θ "
                          f"(got d = {d})")
    flat = lambda idx: int(np.ravel_multi_index(idx, shape))     # noqa: E731
    knots = [[nodes[flat(tuple(k if b == a else 0 for b in range(d)))][a] for k in range(shape[a])]
             for a in range(d)]

    def data(idx, D):
        """∂_D π at node ``idx``: the law (D = ∅), a slope column or a mixed derivative."""
        k = flat(idx)
        return laws[k] if not D else slopes[k][:, D[0]] if len(D) == 1 else mixed[k][D]

    def interpolate(a, idx, D):
        """∂_D π interpolated along the axes a, …, d−1 at the nodes whose first indices are idx."""
        if a == d:
            return data(idx, D)
        return hermite(theta[a], knots[a], [interpolate(a + 1, idx + (k,), D) for k in range(shape[a])],
                       [interpolate(a + 1, idx + (k,), D + (a,)) for k in range(shape[a])])

    return interpolate(0, (), ())


@dataclass
class PolicyFamily:
    """Equilibria of the game (nodes) on a tensor grid in θ and the joint law u(x; θ̂) they define."""

    nodes: list[AffinePolicy]   # each over x̃ = (x, θ), θ-columns −K (the node's θ-gain); C order
    n: int                      # size of the physical state x
    shape: tuple[int, ...] = ()  # nodes per θ-axis (default: all on one axis)
    mixed: np.ndarray | None = None  # (K, T, |S|·m): each node's mixed θ-derivatives (mixed_subsets)
    report: dict = field(default_factory=dict)  # how the grid was built (results.json)

    def __post_init__(self):
        self.shape = tuple(self.shape) or (len(self.nodes),)

    @property
    def size(self) -> int:
        return len(self.nodes)

    @property
    def thetas(self) -> np.ndarray:
        """The nodes' θ_k, shape (K, d)."""
        return np.array([p.x_ref[0, self.n:] for p in self.nodes])

    def flat(self) -> np.ndarray:
        """Per-step data: each node's :meth:`AffinePolicy.flat` and its mixed derivatives, the
        nodes side by side, (T, K·width)."""
        if self.mixed is None:
            return np.hstack([p.flat() for p in self.nodes])
        return np.hstack([np.hstack([p.flat(), D]) for p, D in zip(self.nodes, self.mixed)])

    @cached_property
    def function(self) -> ca.Function:
        """(x, θ̂, p_t) → u, the joint law."""
        m, nt = self.nodes[0].u_ref.shape[1], self.nodes[0].x_ref.shape[1]
        d = nt - self.n
        x, theta = ca.SX.sym("x", self.n), ca.SX.sym("theta", d)
        p = ca.SX.sym("p", self.size * node_width(self.n, d, m, len(mixed_subsets(self.shape))))
        return ca.Function("family", [x, theta, p], [family_expression(x, theta, p, self.shape, m)])

    def __call__(self, t: int, x, theta) -> np.ndarray:
        """u_t(x; θ̂) of every player."""
        return np.asarray(self.function(x, theta, self.flat()[t])).ravel()

    def along(self, X: np.ndarray, theta) -> np.ndarray:
        """u_t(X_t; θ̂) for t = 0..T−1 along the states X (T or T+1, n), (T, m)."""
        T = self.nodes[0].horizon
        out = self.function.map(T)(X[:T].T, ca.repmat(ca.DM(np.asarray(theta, float)), 1, T),
                                   self.flat().T)
        return np.asarray(out).T


def mixed_derivatives(shape: tuple[int, ...], axes: list[np.ndarray], slopes: np.ndarray) -> np.ndarray:
    """Every node's mixed derivatives ∂^|S|π/∂θ_S, S in :func:`mixed_subsets`, from the exact
    slopes ``slopes`` (K, T, m, d) on the grid of knots ``axes``: central differences across the
    grid (second-order one-sided at the ends, first-order with two knots) of the derivatives of
    one order less, averaged over the axes of S. Shape (K, T, |S|·m)."""
    K, T, m, d = slopes.shape
    grid = slopes.reshape(*shape, T, m, d)
    cache: dict = {}

    def derivative(S):
        if len(S) == 1:
            return grid[..., S[0]]
        if S not in cache:
            cache[S] = np.mean([np.gradient(derivative(tuple(b for b in S if b != a)), axes[a], axis=a,
                                            edge_order=2 if shape[a] >= 3 else 1) for a in S], axis=0)
        return cache[S]

    subsets = mixed_subsets(shape)
    if not subsets:
        return np.zeros((K, T, 0))
    return np.concatenate([derivative(S).reshape(K, T, m) for S in subsets], axis=2)


def prior_mean(scenario, j: int) -> np.ndarray:
    """Uncertain player j's prior mean θ̂ʲ₀."""
    est, d = scenario.players[j].estimator, scenario.d
    return np.asarray(ca.evalf(est.mean(ca.DM(est.initial_state(d)), d))).ravel()


def grid_ranges(scenario, uncertain: list[int], options, where: str = "config") -> np.ndarray:
    """[lo, hi] of every θ component, (d, 2): ``grid_range``, or the union over the uncertain
    players of their prior mean ± grid_sigmas·σ₀ (σ₀² the diagonal of Σ₀)."""
    d, names = scenario.d, ", ".join(scenario.theta_names)
    if options.grid_range:
        ranges = np.array(options.grid_range, float).reshape(-1, 2)
        expected = "[lo, hi]" if d == 1 else "[" + ", ".join(["[lo, hi]"] * d) + "]"
        if len(ranges) != d or (d > 1) != isinstance(options.grid_range[0], list):
            raise ConfigError(f"{where}: key 'solver.game.grid_range': θ has d = {d} component"
                              f"{'s' if d > 1 else ''} ({names}): expected {expected} (shape "
                              f"{(2,) if d == 1 else (d, 2)}), got {options.grid_range}")
        return ranges
    lo, hi = np.full(d, np.inf), np.full(d, -np.inf)
    for j in uncertain:
        est = scenario.players[j].estimator
        cov = est.covariance(ca.DM(est.initial_state(d)), d)
        if cov is None:
            raise ConfigError(f"{where}: key 'solver.game.grid_range': player "
                              f"'{scenario.players[j].name}' keeps a point estimate (no prior "
                              f"σ₀): set the grid's {'[lo, hi]' if d == 1 else f'[lo, hi] of each of the {d} components'}")
        mu, sigma = prior_mean(scenario, j), np.sqrt(np.diag(np.asarray(ca.evalf(cov))))
        lo, hi = np.minimum(lo, mu - options.grid_sigmas * sigma), np.maximum(hi, mu + options.grid_sigmas * sigma)
    return np.column_stack([lo, hi])


def grid_axes(scenario, uncertain: list[int], options, where: str = "config") -> list[np.ndarray]:
    """The knots of every θ component: ``grid_nodes`` evenly over its range (:func:`grid_ranges`)."""
    return [np.linspace(lo, hi, options.grid_nodes) for lo, hi in grid_ranges(scenario, uncertain, options, where)]


def grid_thetas(scenario, uncertain: list[int], options, where: str = "config") -> np.ndarray:
    """The grid's θ-nodes (K, d) in C order: the tensor product of :func:`grid_axes`."""
    return np.array(list(itertools.product(*grid_axes(scenario, uncertain, options, where))))


def check_grid_size(scenario, options, nodes: int, node_time_s: float | None, where: str,
                    why: str = "") -> None:
    """A ConfigError naming d, the node count and its estimated time when a grid would need more
    nodes than ``grid_max_nodes``."""
    if nodes <= options.grid_max_nodes:
        return
    took = f" ≈ {nodes * node_time_s:.3g} s ({node_time_s:.3g} s a node)" if node_time_s else ""
    raise ConfigError(f"{where}: key 'solver.game.grid_max_nodes': the grid{why} needs {nodes} "
                      f"nodes for d = {scenario.d} ({' × '.join(scenario.theta_names)}), each a game "
                      f"solve{took}, more than grid_max_nodes = {options.grid_max_nodes}: use fewer "
                      "grid_nodes, a narrower grid (grid_sigmas, grid_range), a looser grid_tolerance, "
                      "the prior expansion, or raise grid_max_nodes")


def family_shape(families: list[PolicyFamily] | None) -> tuple[int, ...] | None:
    """The nodes per θ-axis of the learners' families (one shape for all; (1,) without uncertain
    players; None for ``truth``): what a :class:`BeliefSystem` is built for."""
    if families is None:
        return None
    return families[0].shape if families else (1,)


def learner_families(scenario, options, problem=None, where: str = "config", node_time_s=None,
                     theta=None):
    """Each uncertain player's family for ``options.expansion`` (a list in the order of the
    uncertain players; None for ``truth``: the learners use the game solved at θ*). Every node is
    solved from the scenario's x₀ with ``options`` (iLQGames settings and θ-gain) in the
    learners' information structure (``learners_information``). Where that is not the one played
    (``options.mismatched``), ``truth`` is a family of its own too: one node at θ* (``theta``,
    default the scenario's), the learners' equilibrium there. ``node_time_s``: the time of one
    game solve, for the estimate of a refused grid's time."""
    if options.expansion == "truth" and not options.mismatched:
        return None
    uncertain = [j for j, p in enumerate(scenario.players) if p.uncertain]
    if not uncertain:
        return []
    problem = problem or game_problem(scenario)
    options = options.for_learners()
    if options.expansion == "truth":
        theta = scenario.theta_true if theta is None else np.asarray(theta, float).ravel()
        return [PolicyFamily([node_solve(scenario, options, problem, theta, None, where).policy],
                             scenario.n)] * len(uncertain)
    if options.expansion == "prior":
        solved = {}
        for j in uncertain:
            key = tuple(prior_mean(scenario, j))
            if key not in solved:
                solved[key] = PolicyFamily([node_solve(scenario, options, problem, np.array(key), None,
                                                       where).policy], scenario.n)
        return [solved[tuple(prior_mean(scenario, j))] for j in uncertain]
    axes = grid_axes(scenario, uncertain, options, where)
    check_grid_size(scenario, options, math.prod(len(a) for a in axes), node_time_s, where)
    centre = np.mean([prior_mean(scenario, j) for j in uncertain], axis=0)
    grid = Grid(scenario, options, problem, uncertain, where)
    grid.solve(axes, tuple(int(np.argmin(np.abs(a - c))) for a, c in zip(axes, centre)))
    if options.grid_tolerance:
        refine(grid)
    return [grid.family()] * len(uncertain)


def node_solve(scenario, options, problem, theta, init, where: str, method: str | None = None):
    """The game at the node θ from x₀, started from ``init`` (θ-gain by ``method``, default the
    options'); a SolverError naming the node (and, for the learners' own ``truth`` node, the key
    ``learners_information``) when it does not converge."""
    game = solve_game(scenario, theta=theta, options=options, problem=problem, init=init,
                      theta_gain_method=method)
    if not game.result.converged:
        key = "learners_information" if options.expansion == "truth" else "expansion"
        raise SolverError(f"{where}: key 'solver.game.{key}': the {options.information} game at "
                          f"the expansion node θ = {np.round(theta, 6).tolist()} did not converge "
                          f"({game.result.reason})")
    return game


class Grid:
    """The solved nodes of a tensor grid in θ (knots per axis, games by multi-index), how they were
    started (``grid_predictor``) and what building them cost."""

    def __init__(self, scenario, options, problem, uncertain, where: str):
        self.scenario, self.options, self.problem, self.where = scenario, options, problem, where
        self.uncertain = uncertain
        self.axes: list[np.ndarray] = []
        self.games: dict[tuple, object] = {}
        self.tangents: dict[tuple, np.ndarray] = {}     # dŪ/dθ per node (predictor: tangent)
        self.solves = self.iterations = self.fallbacks = 0
        self.rounds: list[dict] = []
        self.estimates: dict[int, float] = {}
        self.t0 = time.perf_counter()

    # -- starting a node ---------------------------------------------------------------------------
    def slope(self, idx) -> np.ndarray:
        """dŪ/dθ (T, m, d) at a solved node: its θ-gain's tangent, or one fixed-point tangent."""
        if idx not in self.tangents:
            game, opt = self.games[idx], self.options
            dU = game.gain.dU
            if dU is None:
                pr, params = fixed_point_problem(self.problem, game.result)
                dU = pr.fixed_point_tangent(game.result.X, game.result.U, params,
                                            opt.state_regularization, opt.control_regularization,
                                            game.result.information).dU[:, :, self.scenario.n:]
            self.tangents[idx] = dU
        return self.tangents[idx]

    def predict(self, theta, a: int, near: list[tuple]) -> np.ndarray:
        """Controls at θ from solved nodes ``near`` on the line along axis a through θ: the cubic
        Hermite of their controls and tangents dŪ/dθ_a (two nodes: between them or beyond), the
        tangent line of one node."""
        U = [self.games[i].result.U for i in near]
        S = [self.slope(i)[:, :, a] for i in near]
        t = [self.games[i].theta[a] for i in near]
        if len(near) == 1:
            return U[0] + S[0] * (theta[a] - t[0])
        return hermite_piece(theta[a], t[0], t[1], U[0], S[0], U[1], S[1])

    def node(self, theta, a: int | None, near: list[tuple], method: str | None = None):
        """The game at θ (θ-gain by ``method``, default the options'), started from its solved
        neighbours ``near`` on the line along axis a (none: cold): from the first one's controls
        (``neighbour``), or by continuation (``tangent``: :meth:`predict`, iLQGames the
        corrector; from the first neighbour's controls again if the corrector does not converge)."""
        sc, opt, pr = self.scenario, self.options, self.problem
        init = self.games[near[0]].result if near else None
        if near and opt.grid_predictor == "tangent":
            game = solve_game(sc, theta=theta, options=opt, problem=pr, init=self.predict(theta, a, near),
                              theta_gain_method=method)
            self.count(game)
            if game.result.converged:
                return game
            self.fallbacks += 1
        game = node_solve(sc, opt, pr, theta, init, self.where, method)
        self.count(game)
        return game

    def count(self, game) -> None:
        self.solves += 1
        self.iterations += game.result.iterations

    # -- the grid ----------------------------------------------------------------------------------
    def solve(self, axes: list[np.ndarray], first: tuple) -> None:
        """Every node of the tensor grid of ``axes``, along the tree from ``first``: a node's
        parent is its neighbour one step towards ``first`` along the first axis where they
        differ (and its grandparent, on the same line, the second node of a ``tangent``
        prediction). Nodes are solved in order of their distance from ``first``."""
        self.axes = [np.asarray(a, float) for a in axes]
        order = sorted(itertools.product(*(range(len(a)) for a in axes)),
                       key=lambda idx: sum(abs(i - f) for i, f in zip(idx, first)))
        for idx in order:
            a = next((b for b in range(len(idx)) if idx[b] != first[b]), None)
            near = []
            while a is not None and len(near) < 2 and (near[-1] if near else idx)[a] != first[a]:
                prev = near[-1] if near else idx
                near.append(prev[:a] + (prev[a] + (1 if prev[a] < first[a] else -1),) + prev[a + 1:])
            self.games[idx] = self.node(self.theta(idx), a, near)

    def theta(self, idx) -> np.ndarray:
        return np.array([ax[i] for ax, i in zip(self.axes, idx)])

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(a) for a in self.axes)

    def family(self) -> PolicyFamily:
        """The family of the solved nodes (C order), with the mixed derivatives of d ≥ 2."""
        idxs = list(itertools.product(*(range(k) for k in self.shape)))
        nodes = [self.games[i].policy for i in idxs]
        mixed = None
        if mixed_subsets(self.shape):
            mixed = mixed_derivatives(self.shape, self.axes, np.array([self.games[i].gain.K for i in idxs]))
        return PolicyFamily(nodes, self.scenario.n, self.shape, mixed, self.report())

    def report(self) -> dict:
        out = {"shape": list(self.shape), "axes": [a.tolist() for a in self.axes],
               "predictor": self.options.grid_predictor, "solves": self.solves,
               "iterations": self.iterations, "fallbacks": self.fallbacks,
               "time_s": time.perf_counter() - self.t0}
        if self.options.grid_tolerance:
            out |= {"tolerance": self.options.grid_tolerance, "bisections": self.rounds,
                    "error_estimate": float(sum(self.estimates.values())),
                    "error_estimate_per_axis": [self.estimates.get(a) for a in range(len(self.axes))]}
        return out

    def relative_error(self, family: PolicyFamily, game) -> float:
        """max_t |πʲ_t(x_t; θ) − ūʲ_t(θ)| / max |ūʲ| over the uncertain players j, along the
        equilibrium ``game`` at θ (x_t its states); max |ūʲ| is player j's largest control over
        the grid's nodes and ``game`` (one scale for the region, as docs/belief_models.md's
        tables: a game whose controls are small is not held to a tighter bound)."""
        slices, u = self.scenario.control_slices(), family.along(game.result.X[:, :self.scenario.n], game.theta)
        out = 0.0
        for j in self.uncertain:
            scale = max(np.max(np.abs(g.result.U[:, slices[j]])) for g in [game, *self.games.values()])
            error = np.max(np.abs(u[:, slices[j]] - game.result.U[:, slices[j]]))
            out = max(out, float(error / scale) if scale > 0 else float(error))
        return out


def refine(grid: Grid) -> None:
    """Bisect the grid's axes until its estimated action error is below ``grid_tolerance``.

    A test of axis a solves the games at the midpoints of its knots on every line along a
    (continued from the two nodes each lies between; θ-gain ``lq``: the tests only measure) and
    estimates e_a, the largest :meth:`Grid.relative_error` of the family there. Where e_a >
    grid_tolerance / d the bisection is kept (the test games, with their θ-gain, become nodes),
    else the tests are dropped. Rounds test every axis in turn, until a round keeps no bisection:
    the estimates are then those of the family returned, and the report's error estimate is
    Σ_a e_a (the errors along the axes add up inside a cell). A ConfigError (``grid_max_nodes``)
    where a bisection to be kept would need more nodes than allowed."""
    opt, d = grid.options, len(grid.axes)
    while True:
        kept = False
        for a in range(d):
            shape, old = grid.shape, grid.axes[a]
            family, mids = grid.family(), (old[:-1] + old[1:]) / 2
            tests = {}
            for idx in itertools.product(*(range(k) for k in shape)):
                if idx[a] < shape[a] - 1:
                    theta = grid.theta(idx)
                    theta[a] = mids[idx[a]]
                    tests[idx] = grid.node(theta, a, [idx, idx[:a] + (idx[a] + 1,) + idx[a + 1:]], "lq")
            grid.estimates[a] = max(grid.relative_error(family, g) for g in tests.values())
            keep = grid.estimates[a] > opt.grid_tolerance / d
            grid.rounds.append({"axis": grid.scenario.theta_names[a], "error_estimate": grid.estimates[a],
                                "bisected": bool(keep), "knots": int(2 * shape[a] - 1 if keep else shape[a])})
            if not keep:
                continue
            new = shape[:a] + (2 * shape[a] - 1,) + shape[a + 1:]
            check_grid_size(grid.scenario, opt, math.prod(new),
                            (time.perf_counter() - grid.t0) / max(grid.solves, 1), grid.where,
                            f" bisected along {grid.scenario.theta_names[a]} (its estimated error "
                            f"{grid.estimates[a]:.3g} > grid_tolerance / d = {opt.grid_tolerance / d:g}, "
                            f"after {len(grid.rounds)} bisection tests)")
            kept = True
            spread = lambda idx, k: idx[:a] + (2 * idx[a] + k,) + idx[a + 1:]     # noqa: E731
            grid.games = {spread(i, 0): g for i, g in grid.games.items()} | {
                spread(i, 1): g if opt.theta_gain == "lq" else
                game_solution(grid.scenario, grid.problem, g.result, opt.theta_gain, opt)
                for i, g in tests.items()}
            grid.tangents = {spread(i, 0): s for i, s in grid.tangents.items()}
            grid.axes[a] = np.sort(np.concatenate([old, mids]))
        if not kept:
            return
