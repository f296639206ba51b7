"""Feedback-Nash check: can any player lower its own cost by re-optimising alone?

For player i, the others are frozen at their feedback laws uʲ_t = ūʲ_t − Pʲ_t(x − x̄_t); what is
left is a one-player problem in uⁱ, solved from the equilibrium controls by iLQR with a
positive-definiteness check (:func:`.box_ilqr.solve_box_ilqr`: where the control Hessian is not positive
definite it regularises until the step is a descent direction, so a saddle point is left, not
returned). At a (local) feedback Nash equilibrium no player gains: the relative gain
(Jⁱ_eq − Jⁱ_best)/max(1, |Jⁱ_eq|) is zero up to solver tolerance.

:func:`verify_equilibrium` adds the first- and second-order conditions of the LQ game about the
equilibrium nominal (:func:`policy_evaluation`): for every player i and step t the gradient of its
cost-to-go in its own control (zero at a stationary point) and the smallest eigenvalue of its
own-control Hessian Rᵢᵢ + BᵢᵀZᵢ_{t+1}Bᵢ (Zᵢ its value Hessian under the joint law), which must be
positive.

Under hard constraints (``game.constraints``, :mod:`.constraints`) the check is
:func:`constrained_gains`: player i's best response minimises its own cost subject to every
constraint it is subject to (shared or private to it), the others' laws fixed, by the
augmented-Lagrangian iLQR (:func:`.augmented_lagrangian.solve_constrained_ilqr`) started at the
equilibrium controls, with zero multipliers or, for a local test, the player's own equilibrium
multipliers and penalties. A best response that does not become feasible (violation ≤ its
``constraint_tolerance``) or breaks down gains nothing (and is marked not converged). The check
also reports, per constraint, the largest violation along the equilibrium and the steps where
it is active.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from ..io.errors import SolverError
from .augmented_lagrangian import ConstrainedILQROptions, solve_constrained_ilqr
from .policy import AffinePolicy
from .box_ilqr import solve_box_ilqr
from .constraints import ConstraintReport, refuse_constraints, report
from .ilqr import ILQROptions
from .problem import ILQProblem

#: iterations of the best response started off a saddle: enough to show the gain (the player's
#: LQ subproblem is then unbounded below), not to follow it to −∞
OFF_SADDLE_ITERATIONS = 30
NASH_TOLERANCE = 1e-6        #: largest relative unilateral gain (Jⁱ_eq − Jⁱ_br)/max(1, |Jⁱ_eq|)
CURVATURE_TOLERANCE = 1e-9   #: positive definite: λ_min > this × max(1, max|H|)
#: a best response whose cost falls below Jⁱ_eq − UNBOUNDED_DECREASE·max(1, |Jⁱ_eq|) within
#: OFF_SADDLE_ITERATIONS is taken to be unbounded below and not followed further (the lander with
#: a negative effort weight falls by 2.5·10⁴ × |Jⁱ_eq| in 30 iterations; a bounded deviation
#: of the shipped games gains at most 11 %)
UNBOUNDED_DECREASE = 1e3


@dataclass
class UnilateralGain:
    player: int
    equilibrium_cost: float
    best_response_cost: float
    relative_gain: float
    converged: bool
    reason: str = ""


def unilateral_problem(game: ILQProblem, player: int) -> ILQProblem:
    """Player ``player``'s optimal control problem against the others' feedback laws, whose data
    (AffinePolicy.flat() of the joint policy) is the per-step parameter p_t, subject to every
    constraint of the game the player is subject to."""
    n, m = game.n, game.m
    start = sum(game.control_sizes[:player])
    stop = start + game.control_sizes[player]
    p = ca.SX.sym("policy", m * n + m + n)
    P = ca.reshape(p[:m * n], m, n)
    u_ref, x_ref = p[m * n:m * n + m], p[m * n + m:]
    u_feedback = u_ref - P @ (game.x - x_ref)
    v = ca.SX.sym(f"u{player + 1}", stop - start)
    u = ca.vertcat(u_feedback[:start], v, u_feedback[stop:])
    sub = lambda e: ca.substitute(e, game.u, u)  # noqa: E731
    constraints = tuple(replace(c, g=sub(c.g), players=None) for c in game.constraints
                        if player in c.subject(game.n_costs))
    return ILQProblem(game.x, v, p, sub(game.x_next), [sub(game.stage_costs[player])],
                      [game.terminal_costs[player]], [stop - start], game.horizon,
                      name=f"{game.name}_best_response_{player + 1}", jit=game.jit,
                      constants=game.constants, constant_values=game.constant_values,
                      constraints=constraints)


class UnilateralView:
    """Player i's best-response problem against the others' fixed laws uʲ = ūʲ − Pʲ(x − x̄), as
    the one-player problem interface :func:`.box_ilqr.solve_box_ilqr` uses (``lq_approximation``,
    ``rollout``, ``costs``), evaluated through the game's own compiled maps: no new Functions.

    With δu₋ᵢ = −P₋ᵢδx the LQ approximation is the game's composed by the chain rule (the others'
    laws are affine): A' = A − B₋ᵢP₋ᵢ, B' = Bᵢ, Q' = Q + P₋ᵢᵀR₋ᵢ₋ᵢP₋ᵢ − S₋ᵢᵀP₋ᵢ − P₋ᵢᵀS₋ᵢ,
    l' = l − P₋ᵢᵀr₋ᵢ, R' = Rᵢᵢ, r' = rᵢ, S' = Sᵢ − Rᵢ₋ᵢP₋ᵢ (player i's cost blocks); the same
    problem as :func:`unilateral_problem`, without building it."""

    def __init__(self, game: ILQProblem, policy: AffinePolicy, player: int):
        self.game, self.policy, self.player = game, policy, player
        start = sum(game.control_sizes[:player])
        self.own = np.zeros(game.m, bool)
        self.own[start:start + game.control_sizes[player]] = True
        self.horizon, self.n, self.m = game.horizon, game.n, int(self.own.sum())
        self.n_p, self.n_costs, self.control_sizes = 0, 1, [self.m]
        self.name = f"{game.name}_best_response_{player + 1}"
        self._zero = game.zero_parameters()

    def zero_parameters(self) -> np.ndarray:
        return np.zeros((self.horizon, 0))

    def joint(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        """The joint controls along X: player i's U, the others' laws."""
        pol, T = self.policy, self.horizon
        Uj = pol.u_ref - np.einsum("tmn,tn->tm", pol.P, X[:T] - pol.x_ref)
        Uj[:, self.own] = U
        return Uj

    def costs(self, X, U, Pm) -> np.ndarray:
        return self.game.costs(X, self.joint(X, U), self._zero)[[self.player]]

    def rollout(self, x0, U_ref, X_ref, P, alpha, Pm, *, lower=None, upper=None):
        """The game's rollout of player i's law u = U_ref − P(x − X_ref) − α with the others'
        laws re-centred on X_ref (ū − P(x − x̄) = [ū − P(X_ref − x̄)] − P(x − X_ref))."""
        pol, T = self.policy, self.horizon
        Xr = np.asarray(X_ref, float)[:T]
        u_ref = pol.u_ref - np.einsum("tmn,tn->tm", pol.P, Xr - pol.x_ref)
        u_ref[:, self.own] = U_ref
        gains = pol.P.copy()
        gains[:, self.own] = P
        a = np.zeros((T, self.game.m))
        a[:, self.own] = alpha
        bounds = {}
        if lower is not None or upper is not None:
            bounds = {key: np.where(self.own, 0.0, sign * np.inf) for key, sign in
                      (("lower", -1), ("upper", 1))}
            bounds["lower"][self.own], bounds["upper"][self.own] = lower, upper
        X, Uj = self.game.rollout(x0, u_ref, Xr, gains, a, self._zero, **bounds)
        return X, Uj[:, self.own]

    def lq_approximation(self, X, U, Pm) -> dict:
        lq = self.game.lq_approximation(X, self.joint(X, U), self._zero)
        i, o, q = self.player, self.own, ~self.own
        Po = self.policy.P[:, q]                                        # (T, m₋ᵢ, n)
        A, B, R, r, S = lq["A"], lq["B"], lq["R"][:, i], lq["r"][:, i], lq["S"][:, i]
        Q, l = lq["Q"][:, i].copy(), lq["l"][:, i].copy()
        T = self.horizon
        Roo, Rio, So = R[:, q][:, :, q], R[:, o][:, :, q], S[:, q]
        PS = np.einsum("tkn,tkj->tnj", Po, So)
        Q[:T] += np.einsum("tkn,tkl,tlj->tnj", Po, Roo, Po) - PS - PS.transpose(0, 2, 1)
        l[:T] -= np.einsum("tkn,tk->tn", Po, r[:, q])
        return {"A": A - np.einsum("tnk,tkj->tnj", B[:, :, q], Po), "B": B[:, :, o].copy(),
                "Q": Q[:, None], "l": l[:, None], "R": R[:, o][:, :, o][:, None],
                "r": r[:, o][:, None], "S": (S[:, o] - np.einsum("tik,tkn->tin", Rio, Po))[:, None]}


def unilateral_gains(game: ILQProblem, policy: AffinePolicy, x0: np.ndarray,
                     options: ILQROptions | None = None, *,
                     directions: dict | None = None) -> list[UnilateralGain]:
    """Each player's best-response gain against the others' fixed laws in ``policy``.

    The best response starts at the equilibrium controls; ``directions`` = {player: (t, v)} adds a
    second start with that player's control at step t moved along v (a direction of negative
    curvature, from which a descent method leaves a saddle), and the lower cost counts."""
    refuse_constraints(game, "unilateral_gains", "constrained_gains")
    X, U = game.rollout(x0, policy.u_ref, policy.x_ref, policy.P, np.zeros_like(policy.u_ref),
                        game.zero_parameters())
    J_eq = game.costs(X, U, game.zero_parameters())
    starts, out = np.cumsum([0] + list(game.control_sizes)), []
    for i in range(len(game.control_sizes)):
        problem, own = UnilateralView(game, policy, i), U[:, starts[i]:starts[i + 1]]
        inits = [own]
        if directions and i in directions:
            inits.append(off_saddle_start(own, *directions[i]))
        opt = options or ILQROptions()
        off_saddle = replace(opt, max_iterations=min(opt.max_iterations, OFF_SADDLE_ITERATIONS))
        results, failures = [], []
        for k, u in enumerate(inits):
            try:
                results.append(solve_box_ilqr(problem, x0, init=u,
                                              options=opt if k == 0 else off_saddle))
            except SolverError as exc:      # a start that breaks down finds nothing: no gain
                failures.append(str(exc))
        br = min(results, key=lambda r: r.cost, default=None)
        cost = float(J_eq[i]) if br is None else min(br.cost, float(J_eq[i]))
        converged = br is not None and br.converged and not failures
        reason = "; ".join(([br.reason] if br is not None else []) + failures)
        out.append(UnilateralGain(i, float(J_eq[i]), cost,
                                  (float(J_eq[i]) - cost) / max(1.0, abs(float(J_eq[i]))),
                                  converged, reason))
    return out


def off_saddle_start(own: np.ndarray, t: int, v, sign: float = 1.0) -> np.ndarray:
    """A player's controls ``own`` (T, mᵢ) moved at step t along ``sign``·v by max(1, max|own|)."""
    moved = own.copy()
    moved[t] += sign * max(1.0, np.max(np.abs(own))) * np.asarray(v)
    return moved


@dataclass
class BestResponse:
    """A player's best response against the others' fixed laws, followed to its local optimum."""

    player: int
    equilibrium_cost: float          #: Jⁱ at the profile it deviates from
    cost: float                      #: Jⁱ of the best response (Jⁱ_eq when no start lowered it)
    start: str                       #: the start it came from: equilibrium, +v or −v at step t
    converged: bool                  #: box iLQR converged (False: iteration limit, or unbounded)
    bounded: bool                    #: its cost did not fall by UNBOUNDED_DECREASE·max(1, |Jⁱ_eq|)
    reason: str                      #: why each start stopped (and the starts that broke down)
    U: np.ndarray | None = None      #: the joint controls along it (the others' laws), (T, m)

    @property
    def relative_gain(self) -> float:
        return (self.equilibrium_cost - self.cost) / max(1.0, abs(self.equilibrium_cost))


def best_response(game: ILQProblem, policy: AffinePolicy, x0: np.ndarray, player: int,
                  direction: tuple | None = None,
                  options: ILQROptions | None = None) -> BestResponse:
    """Player ``player``'s best response against the others' laws in ``policy``, to its local
    optimum: box iLQR from the equilibrium controls or, given its direction of negative curvature
    (t, v) (a saddle, where a descent method started at the equilibrium does not move), from both
    off-saddle starts ±v at step t; the lowest cost wins. Each start runs OFF_SADDLE_ITERATIONS
    iterations and, unless converged or unbounded below (UNBOUNDED_DECREASE), continues to the
    iteration limit of ``options``."""
    opt = options or ILQROptions()
    zero = game.zero_parameters()
    X, U = game.rollout(x0, policy.u_ref, policy.x_ref, policy.P, np.zeros_like(policy.u_ref), zero)
    J = float(game.costs(X, U, zero)[player])
    floor = J - UNBOUNDED_DECREASE * max(1.0, abs(J))
    view = UnilateralView(game, policy, player)
    own = U[:, view.own]
    if direction is None:
        inits = {"the equilibrium": own}
    else:
        t, v = direction
        inits = {f"{'+' if s > 0 else '−'}v at t = {t}": off_saddle_start(own, t, v, s) for s in (1.0, -1.0)}
    first = replace(opt, max_iterations=min(opt.max_iterations, OFF_SADDLE_ITERATIONS))
    rest = replace(opt, max_iterations=max(1, opt.max_iterations - first.max_iterations))
    found, reasons = [], []
    for name, init in inits.items():
        try:
            r = solve_box_ilqr(view, x0, init=init, options=first)
            bounded = r.cost >= floor
            if not r.converged and bounded and opt.max_iterations > first.max_iterations:
                r = solve_box_ilqr(view, x0, init=r, options=rest)
                bounded = r.cost >= floor
        except SolverError as exc:        # a start that breaks down finds nothing
            reasons.append(f"from {name}: {exc}")
            continue
        reasons.append(f"from {name}: {r.reason}" + ("" if bounded else
                       f"; its cost {r.cost:.4g} fell below {floor:.4g}: unbounded below"))
        found.append((r, name, bounded))
    if not found:
        return BestResponse(player, J, J, "", False, True, "; ".join(reasons))
    r, name, bounded = min(found, key=lambda f: f[0].cost)
    if r.cost >= J:
        return BestResponse(player, J, J, name, r.converged, bounded, "; ".join(reasons))
    return BestResponse(player, J, r.cost, name, r.converged and bounded, bounded,
                        "; ".join(reasons), view.joint(r.X, r.U))


@dataclass
class EquilibriumCheck:
    """First- and second-order Nash conditions and the unilateral gains of a solution (feedback:
    :func:`verify_equilibrium`; open loop:
    :func:`.open_loop_check.verify_open_loop_equilibrium`)."""

    first_order_residual: float     # max over players and t of |∂Qᵢ_t/∂uⁱ| (zero at a stationary point)
    curvature: np.ndarray           # (N, T): λ_min(Rᵢᵢ + BᵢᵀZᵢ_{t+1}Bᵢ) (Zᵢ: see the verifier)
    positive_definite: list[bool]   # per player: λ_min > tolerance × max(1, max|H|) at every t
    gains: list[UnilateralGain]
    #: {player: (t, v)}: the step and unit direction of its most negative curvature, where its
    #: Hessian is not positive definite
    directions: dict = field(default_factory=dict)

    def deviators(self, tolerance: float = NASH_TOLERANCE) -> list[int]:
        """The players that fail the test: a Hessian not positive definite, or a relative gain
        above ``tolerance``."""
        return [i for i, (pd, g) in enumerate(zip(self.positive_definite, self.gains))
                if not pd or g.relative_gain > tolerance]

    @property
    def min_curvature(self) -> np.ndarray:
        return self.curvature.min(axis=1)

    @property
    def curvature_step(self) -> np.ndarray:
        return self.curvature.argmin(axis=1)


def policy_evaluation(lq: dict, P: np.ndarray, sizes) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Every player's own-control gradient and Hessian of its cost-to-go under the joint law
    δu = −P δx about the nominal: with each player's value Vᵢ_{t+1} = ½δxᵀZᵢδx + ζᵢᵀδx under that
    law (Zᵢ ← Qᵢ + PᵀRᵢP − SᵢᵀP − PᵀSᵢ + FᵀZᵢF, ζᵢ ← lᵢ − Pᵀrᵢ + Fᵀζᵢ, F = A − BP), player i's
    step-t gradient rᵢ,own + Bᵢᵀζᵢ_{t+1} and Hessian Rᵢ,own + BᵢᵀZᵢ_{t+1}Bᵢ; shapes (T, mᵢ) and
    (T, mᵢ, mᵢ) per player."""
    A, B, Q, l, R, r, S = (lq[k] for k in ("A", "B", "Q", "l", "R", "r", "S"))
    T = B.shape[0]
    owns = [slice(a, a + mi) for a, mi in zip(np.cumsum([0] + list(sizes)), sizes)]
    grads = [np.empty((T, mi)) for mi in sizes]
    hessians = [np.empty((T, mi, mi)) for mi in sizes]
    Z, zeta = Q[T].copy(), l[T].copy()                     # every player at once: (N, n, n), (N, n)
    for t in range(T - 1, -1, -1):
        Pt, Bt = P[t], B[t]
        F = A[t] - Bt @ Pt
        BZ = Bt.T @ Z                                      # (N, m, n)
        g, H = r[t] + np.einsum("nm,in->im", Bt, zeta), R[t] + BZ @ Bt
        for i, own in enumerate(owns):
            grads[i][t], hessians[i][t] = g[i, own], H[i, own, own]
        PS = Pt.T @ S[t]
        Z = Q[t] + Pt.T @ R[t] @ Pt - PS - PS.transpose(0, 2, 1) + F.T @ Z @ F
        Z = 0.5 * (Z + Z.transpose(0, 2, 1))
        zeta = l[t] - np.einsum("mn,im->in", Pt, r[t]) + np.einsum("kn,ik->in", F, zeta)
    return grads, hessians


def verify_equilibrium(game: ILQProblem, policy: AffinePolicy, x0: np.ndarray, X: np.ndarray,
                       U: np.ndarray, *, tolerance: float = CURVATURE_TOLERANCE,
                       options: ILQROptions | None = None) -> EquilibriumCheck:
    """The conditions of the module docstring at the equilibrium nominal (X, U) with ``policy``
    (a policy evaluation of its gains, independent of the solver's Riccati recursion); a game
    with constraints is refused (its test is :func:`constrained_gains`)."""
    refuse_constraints(game, "verify_equilibrium", "constrained_gains")
    grads, H = policy_evaluation(game.lq_approximation(X, U, game.zero_parameters()), policy.P,
                                 game.control_sizes)      # (the LQ arrays are freed here)
    return equilibrium_check(game, policy, x0, grads, H, tolerance, options)


def equilibrium_check(game: ILQProblem, policy: AffinePolicy, x0: np.ndarray, grads: list,
                      H: list, tolerance: float, options: ILQROptions | None) -> EquilibriumCheck:
    """The check of every player's own-control gradients and Hessians ((T, mᵢ), (T, mᵢ, mᵢ)) and
    unilateral gains against the others' laws in ``policy``, the best response also started off
    the saddle where a Hessian is not positive definite (along its most negative direction)."""
    curvature = np.array([np.linalg.eigvalsh(h).min(axis=1) for h in H])
    pd = [bool(np.all(c > tolerance * max(1.0, np.max(np.abs(h))))) for c, h in zip(curvature, H)]
    directions = {}
    for i, (c, h) in enumerate(zip(curvature, H)):
        if not pd[i]:                      # start the deviation test off the saddle too
            t = int(np.argmin(c))
            directions[i] = (t, np.linalg.eigh(h[t])[1][:, 0])
    residual = max(float(np.max(np.abs(g))) for g in grads)
    return EquilibriumCheck(residual, curvature, pd,
                            unilateral_gains(game, policy, x0, options, directions=directions),
                            directions)


@dataclass
class ConstrainedGain(UnilateralGain):
    """A player's constrained best response: its gain and its constraints' state along it."""

    feasible: bool = False           #: the best response meets its constraints to tolerance
    constraints: list[ConstraintReport] = field(default_factory=list)


@dataclass
class ConstrainedCheck:
    """Each player's constrained best-response gain, and every constraint along the
    equilibrium (largest violation, where, active steps)."""

    gains: list[ConstrainedGain]
    constraints: list[ConstraintReport]

    @property
    def max_violation(self) -> float:
        return max((c.max_violation for c in self.constraints), default=0.0)


def constrained_gains(game: ILQProblem, policy: AffinePolicy, x0: np.ndarray,
                      options: ConstrainedILQROptions | None = None,
                      multipliers: dict | None = None, penalties: dict | None = None
                      ) -> ConstrainedCheck:
    """The check of the module docstring for a game with constraints (the equilibrium: the
    rollout of ``policy`` from x₀). ``multipliers`` and ``penalties`` (a constrained result's)
    start each best response at the player's own equilibrium multipliers and penalties: a
    local test, like the unconstrained one (the AL iLQR stays at a KKT point that is a local
    minimum of the player's problem, at a penalty above the threshold at which the augmented
    Lagrangian is locally convex there). From zero multipliers and ``initial_penalty``
    (default) the first inner solves leave the equilibrium and the best response may end at
    another local minimum (a non-local deviation against the others' affine laws)."""
    opt = options or ConstrainedILQROptions()
    Pm = game.zero_parameters()
    X, U = game.rollout(x0, policy.u_ref, policy.x_ref, policy.P, np.zeros_like(policy.u_ref), Pm)
    J_eq = game.costs(X, U, Pm)
    at_equilibrium = report(game.constraints, *game.constraint_values(X, U, Pm),
                            opt.constraint_tolerance, f"{game.name}: the equilibrium")
    starts, gains = np.cumsum([0] + list(game.control_sizes)), []
    for i in range(len(game.control_sizes)):
        J = float(J_eq[i])
        try:
            mine = [{name: {0: by_player[i]} for name, by_player in (given or {}).items()
                     if i in by_player} for given in (multipliers, penalties)]
            br = solve_constrained_ilqr(unilateral_problem(game, i), x0, params=policy.flat(),
                                        init=U[:, starts[i]:starts[i + 1]], options=opt,
                                        multipliers=mine[0], penalties=mine[1])
        except SolverError as exc:         # a best response that breaks down finds nothing
            gains.append(ConstrainedGain(i, J, J, 0.0, False, str(exc)))
            continue
        cost = min(br.cost, J) if br.feasible else J
        gains.append(ConstrainedGain(i, J, cost, (J - cost) / max(1.0, abs(J)), br.converged,
                                     br.reason, br.feasible, br.constraints))
    return ConstrainedCheck(gains, at_equilibrium)
