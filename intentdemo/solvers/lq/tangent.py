"""The derivative of an iLQGames fixed point with respect to x₀, by one backward and one forward
sweep over the horizon (the tangent of the game's own recursion, solved like a Riccati recursion).

A converged nominal (X̄, Ū) satisfies x_{t+1} = f(x_t, u_t) from x₀ and α_t = 0 at every t, where
α_t is the feed-forward of the backward step (Z_t, ζ_t, α_t) = Φ(Z_{t+1}, ζ_{t+1}, x_t, u_t) of the
LQ game about the nominal (:func:`~.riccati.riccati_step` on the exact Jacobians and Hessians),
from (Z_T, ζ_T) = Ψ(x_T). Perturbing x₀ by δx₀ and keeping α = 0 gives the linear two-point
problem

    δx_{t+1} = A δx_t + B δu_t,  δx₀ given,
    δw_t = Φ_w'·(δw_{t+1}, δx_t, δu_t),  δw_T = Ψ'·δx_T,     w = (Z, ζ): every player's value,
    0 = Φ_α'·(δw_{t+1}, δx_t, δu_t),

whose coefficients hold the second and third derivatives of f and the costs and the derivative
of every player's gains (the Riccati recursion's own derivative). It is solved by invariant
embedding, as a Riccati recursion solves an LQ problem: with δw_{t+1} = W_{t+1} δx_{t+1}
(W = (𝒩, M): ∂Z/∂x, ∂ζ/∂x along the perturbed fixed point), the condition on α gives the tangent
feedback δu_t = −K̂_t δx_t,

    K̂_t = (Φ_α'·(W_{t+1}B, 0, I))⁻¹ Φ_α'·(W_{t+1}A, I, 0),   F̂_t = A − B K̂_t,
    W_t = Φ_w'·(W_{t+1}F̂_t, I, −K̂_t),

and the forward sweep δx_{t+1} = F̂_t δx_t, δu_t = −K̂_t δx_t. One backward sweep serves every
direction of x₀ (W carries n directions: the full Jacobian ∂(X̄, Ū)/∂x₀ costs no more than one
column), and none can serve one direction alone: K̂_t needs W in all n. The products Φ'·(…) are
CasADi forward derivatives of the step (n + m and n directions at once); no linear system over
the horizon is formed or iterated on. α = G⁻¹h solves the players' first-order conditions
(:func:`~.riccati.first_order_conditions`), so δα = G⁻¹(δh − δG ᾱ): the condition δα = 0 is
taken as δρ = 0 for ρ = h − G ᾱ with ᾱ held at the step's α (the same K̂, without the
derivative of the solve). Its cost per step is about N·n⁴ (𝒩 has N·n³ numbers).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ...io.errors import SolverError
from .open_loop import costate_products, open_loop_step
from .riccati import first_order_conditions, reverse_columns, riccati_step, value_products

#: The backward step of each information structure and the products (ZᵢB or MᵢᵀB) whose rows
#: enter its players' first-order conditions (:func:`~.riccati.first_order_conditions`).
STEPS = {"feedback": (riccati_step, value_products),
         "open_loop": (open_loop_step, costate_products)}


@dataclass
class Tangent:
    """∂X̄/∂x₀ (T+1, n, n) and ∂Ū/∂x₀ (T, m, n) of a fixed point (column k: the direction e_k of
    x₀), and the fixed point's residual α (T, m) (zero at an exact fixed point)."""

    dX: np.ndarray
    dU: np.ndarray
    alpha: np.ndarray


def check_tangent(tangent: Tangent, where: str = "") -> None:
    """Raise a SolverError naming the step whose tangent feedback is not finite. A singular step
    system at t makes every step ≤ t non-finite (the backward sweep carries it to t = 0), so
    the last non-finite step is where it is singular."""
    bad = ~np.isfinite(tangent.dU).all(axis=(1, 2))
    if bad.any():
        t = int(np.flatnonzero(bad)[-1])
        raise SolverError(f"{where}the fixed-point tangent sweep produced non-finite values at step "
                          f"t = {t}: the matrix of its step system there (∂α_t/∂u_t through the "
                          "values' derivatives) is singular or too ill-conditioned to solve")


def tangent_step(name: str, x: ca.SX, u: ca.SX, p: ca.SX, kappa: ca.SX, eps: ca.SX, value,
                 lq_data, sizes, kind=ca.MX, information: str = "feedback") -> ca.Function:
    """(Z, ζ, 𝒩, M, x, u, p, κ, ε) → (Z⁻, ζ⁻, 𝒩⁻, M⁻, K̂ᵀ, F̂ᵀ, α): one step of the backward sweep.

    ``value`` is (Z, ζ) of :func:`~.riccati.value_symbols` (n × N·n, n × N) and ``lq_data`` the
    LQ game's (A, B, [Q], [l], [R], [r], [S]) as SX expressions of (x, u, p, κ, ε). 𝒩 (N·n² × n)
    holds ∂vec(Z)/∂x and M (N·n × n) ∂vec(ζ)/∂x, column k the direction e_k. ``kind`` ca.SX
    builds one SX Function, ca.MX a matrix-level one over the SX LQ data. ``information``
    (:data:`STEPS`): the tangent of the feedback recursion's fixed point, or with
    ``"open_loop"`` of the open-loop one (Z, ζ the costate maps Mᵢ, mᵢ of
    :func:`~.open_loop.open_loop_step`: the sweep is the same, only the step differs)."""
    Z, zeta = value
    n, N, m = x.numel(), zeta.shape[1], u.numel()
    if kind is ca.SX:
        syms, (A, B, *per_player) = [Z, zeta, x, u, p, kappa, eps], lq_data
    else:
        A, B, *per_player = lq_data
        lq = ca.Function(f"{name}_lq_data", [x, u, p, kappa, eps],
                         [A, B, *(M for Ms in per_player for M in Ms)])
        syms = [ca.MX.sym(s, v.shape) for s, v in zip(("Z", "zeta", "x", "u", "p", "kappa", "eps"),
                                                       (Z, zeta, x, u, p, kappa, eps))]
        A, B, *data = lq(*syms[2:])
        per_player = [data[k * N:(k + 1) * N] for k in range(5)]
    Zs, zs = syms[:2]
    Zl, zl = [Zs[:, i * n:(i + 1) * n] for i in range(N)], [zs[:, i] for i in range(N)]
    one_step, products = STEPS[information]
    Zn, zn, _, alpha = one_step(Zl, zl, A, B, *per_player, tuple(sizes))
    value_map = ca.Function(f"{name}_value_step", syms, [ca.horzcat(*Zn), ca.horzcat(*zn)])
    alpha_map = ca.Function(f"{name}_alpha_step", syms, [alpha])
    # δα = G⁻¹(δh − δG ᾱ): δα = 0 is δρ = 0 for ρ = h − G ᾱ, ᾱ held at the step's α (no
    # derivative of the solve for α is needed)
    G, Y = first_order_conditions(products(Zl, B), zl, A, B, *per_player[2:], tuple(sizes))
    abar = kind.sym("alpha", m)
    residual_map = ca.Function(f"{name}_condition_residual", [*syms, abar], [Y[:, n] - G @ abar])

    Nz, Mz = kind.sym("dZ_dx", N * n * n, n), kind.sym("dzeta_dx", N * n, n)

    def seeds(dX, dx, du):
        """Seeds of the step's inputs for the directions (columns) δx_{t+1} = dX, δx_t = dx,
        δu_t = du: δZ_{t+1} = 𝒩 dX, δζ_{t+1} = M dX (horizontally stacked per direction)."""
        k = dX.shape[1]
        return [ca.reshape(Nz @ dX, n, N * n * k), ca.reshape(Mz @ dX, n, N * k), dx, du,
                kind(p.numel(), k), kind(kappa.numel(), k), kind(eps.numel(), k)]

    Zo, zo = value_map(*syms)
    ao = alpha_map(*syms)
    I = kind.eye(n + m)
    Ja = residual_map.forward(n + m)(*syms, ao, residual_map(*syms, ao),
                                     *seeds(ca.horzcat(A, B), I[:n, :], I[n:, :]),
                                     kind(m, n + m))
    K = ca.solve(Ja[:, n:], Ja[:, :n])
    F = A - B @ K
    dZ, dz = value_map.forward(n)(*syms, Zo, zo, *seeds(F, kind.eye(n), -K))
    return ca.Function(f"{name}_tangent_step", [Zs, zs, Nz, Mz, *syms[2:]],
                       [ca.densify(v) for v in (Zo, zo, ca.reshape(dZ, N * n * n, n),
                                                ca.reshape(dz, N * n, n), K.T, F.T, ao)])


def tangent_terminal(name: str, x: ca.SX, kappa: ca.SX, eps: ca.SX, terminal: ca.Function
                     ) -> ca.Function:
    """(x_T, κ, ε) → (Z_T, ζ_T, 𝒩_T, M_T): the terminal value and its derivative in x_T."""
    ZT, zT = terminal(x, kappa, eps)
    return ca.Function(f"{name}_tangent_terminal", [x, kappa, eps],
                       [ZT, zT, ca.densify(ca.jacobian(ca.vec(ZT), x)),
                        ca.densify(ca.jacobian(ca.vec(zT), x))])


def tangent_sweep(name: str, step: ca.Function, terminal: ca.Function, horizon: int, n: int,
                  m: int, n_p: int, n_k: int) -> ca.Function:
    """(X, U, Pm, κ, ε) → (∂X̄/∂x₀, ∂Ū/∂x₀, α) in the numpy layout (T+1, n, n), (T, m, n), (T, m):
    the backward sweep of ``step`` from ``terminal`` and the forward sweep of its feedback."""
    T = horizon
    X, U, Pm = ca.MX.sym("X", n, T + 1), ca.MX.sym("U", m, T), ca.MX.sym("Pm", n_p, T)
    K, e = ca.MX.sym("kappa", n_k), ca.MX.sym("eps", 2)
    ZT, zT, NT, MT = terminal(X[:, T], K, e)
    *_, Kt, Ft, alphas = step.mapaccum("tangent_backward", T, 4)(
        ZT, zT, NT, MT, reverse_columns(X[:, :T], 1), reverse_columns(U, 1),
        reverse_columns(Pm, 1), ca.repmat(K, 1, T), ca.repmat(e, 1, T))
    kind = ca.SX if step.is_a("SXFunction") else ca.MX     # the step's: MX products are C loops
    Xi, Kf, Ff = kind.sym("Xi", n, n), kind.sym("Kt", n, m), kind.sym("Ft", n, n)
    forward = ca.Function(f"{name}_tangent_forward_step", [Xi, Kf, Ff], [Xi @ Ff, -(Xi @ Kf)])
    dX, dU = forward.mapaccum("tangent_forward", T)(ca.MX.eye(n), reverse_columns(Kt, m),
                                                      reverse_columns(Ft, n))
    return ca.Function(f"{name}_tangent", [X, U, Pm, K, e],
                       [ca.densify(v) for v in (ca.horzcat(ca.MX.eye(n), dX), dU,
                                                reverse_columns(alphas, 1))])
