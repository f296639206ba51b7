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
column), and none can serve one direction alone: K̂_t needs W in all n. No linear system over
the horizon is formed or iterated on. α = G⁻¹h solves the players' first-order conditions
(:func:`~.riccati.first_order_conditions`), so δα = G⁻¹(δh − δG ᾱ): the condition δα = 0 is
taken as δρ = 0 for ρ = h − G ᾱ with ᾱ held at the step's α (the same K̂, without the
derivative of the solve). Its cost per step is about N·n⁴ (𝒩 has N·n³ numbers).

The products Φ'·(…) are, for small games, SX forward derivatives of the step (n + m and n
directions at once, one SX Function: :func:`tangent_step`); for large ones the feedback step
differentiated by hand into a few large matrix products over all directions at once, the LQ
data's third derivatives from their own (sparse) Jacobian (:func:`batched_tangent_step`, MX),
and the open-loop step's MX forward derivatives.
:class:`TangentSweep` loops over the knots calling the step (interpreted or compiled alike).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ...io.errors import SolverError
from .open_loop import costate_products, open_loop_step
from .riccati import (closed_loop, coupled_gains, first_order_conditions, riccati_step,
                      stage_terms, value_products)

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
    builds one SX Function (the step's forward derivatives by SX's own), ca.MX a matrix-level one
    over the SX LQ data: for feedback the batched step of :func:`batched_tangent_step`, else the
    MX step's forward derivatives. ``information`` (:data:`STEPS`): the tangent of the feedback
    recursion's fixed point, or with ``"open_loop"`` of the open-loop one (Z, ζ the costate maps
    Mᵢ, mᵢ of :func:`~.open_loop.open_loop_step`: the sweep is the same, only the step
    differs)."""
    if kind is ca.MX and information == "feedback":
        return batched_tangent_step(name, x, u, p, kappa, eps, value, lq_data, sizes)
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


def batched_tangent_step(name: str, x: ca.SX, u: ca.SX, p: ca.SX, kappa: ca.SX, eps: ca.SX,
                         value, lq_data, sizes) -> ca.Function:
    """The step of :func:`tangent_step` as a few large matrix products (MX), for large n.

    The Riccati step (:func:`~.riccati.riccati_step`) differentiated by hand in all directions
    at once. With the step's quantities at the nominal, Λᵢ = RᵢP − Sᵢ − BᵀZᵢF, wᵢ = ζᵢ + Zᵢβ,
    gᵢ = Rᵢα − rᵢ − Bᵀwᵢ, Uᵢ = Mᵢ + Vᵢ (Vᵢ[:, k] = (∂Zᵢ/∂x_k) β), and δα = 0 along the fixed
    point (the condition K̂ is made from):

        ∂ρ/∂(x, u) = J_ρ + rowsᵢ(BᵀUᵢ) [A B],          K̂ = (∂ρ/∂u)⁻¹ ∂ρ/∂x,  F̂ = A − BK̂,

    and in the directions (e_j, −K̂e_j) of (x, u), with δZᵢ = 𝒩ᵢF̂, δζᵢ = MᵢF̂ at t + 1,
    Δ = δA − δB P and the LQ data's derivatives δA, δB, δQᵢ, δRᵢ, δSᵢ:

        G δP   = D_P + rowsᵢ(Bᵀ δZᵢ F),
        δZᵢ⁻  = δQᵢ + PᵀδRᵢP − δSᵢᵀP − PᵀδSᵢ + ΔᵀZᵢF + (ZᵢF)ᵀΔ + ΛᵢᵀδP + δPᵀΛᵢ + FᵀδZᵢF,
        δζᵢ⁻  = D_ζᵢ + δPᵀgᵢ + FᵀUᵢF̂,

    where J_ρ, D_P, D_ζᵢ are the LQ data's part of those derivatives (:func:`_held_terms`: a
    small SX Jacobian) and δA … δSᵢ come from the data's own Jacobian (:func:`_data_jacobian`,
    the third derivatives of f and the costs), both contracted with the directions [I; −K̂].
    Every product runs over the n directions at once, the directions' matrices stacked one under
    the other (a long left factor: the compiled loops vectorise), which for the symmetric Zᵢ
    and their derivatives is the transpose of the matrices side by side."""
    n, N, m = x.numel(), len(sizes), u.numel()
    nominal = _nominal_step(name, x, u, p, kappa, eps, value, lq_data, sizes)
    data = _data_jacobian(name, x, u, p, kappa, eps, lq_data)
    Zs, zs = ca.MX.sym("Z", n, N * n), ca.MX.sym("zeta", n, N)
    Nz, Mz = ca.MX.sym("dZ_dx", N * n * n, n), ca.MX.sym("dzeta_dx", N * n, n)
    xs, us, ps = ca.MX.sym("x", n), ca.MX.sym("u", m), ca.MX.sym("p", p.numel())
    ks, es = ca.MX.sym("kappa", kappa.numel()), ca.MX.sym("eps", eps.numel())
    A, B, Q, l, R, r, S_, ZB, G, P, alpha = nominal(Zs, zs, xs, us, ps, ks, es)
    Ql, ll, Rl, rl, Sl, ZBl = (_blocks(M, N, M.shape[1] // N) for M in (Q, l, R, r, S_, ZB))
    F, beta = closed_loop(A, B, P, alpha)
    F = ca.densify(F)          # (nearly dense: its products run as the dense, vectorised loops)
    ZFl = [Zs[:, i * n:(i + 1) * n] @ A - ZBl[i] @ P for i in range(N)]
    wl = [zs[:, i] + Zs[:, i * n:(i + 1) * n] @ beta for i in range(N)]
    Lam = [Rl[i] @ P - Sl[i] - B.T @ ZFl[i] for i in range(N)]
    g = [Rl[i] @ alpha - rl[i] - B.T @ wl[i] for i in range(N)]
    rows, In, Im = _rows(sizes), ca.MX.eye(n), ca.MX.eye(m)
    times_alpha_B, times_alpha_R = ca.kron(alpha.T, In), ca.kron(alpha.T, Im)   # vec δ ↦ δ·α
    # ∂ρ/∂(x, u): the data's part (δ of the unit directions) and the values' part
    Jd = data(xs, us, ps, ks, es)
    eA, eB, _, _, eR, er, _ = _split_data(Jd, n, m, N)
    BU, Jr = [], []
    stacks = [ca.reshape(Nz[i * n * n:(i + 1) * n * n, :], n, n * n).T for i in range(N)]
    U = [Mz[i * n:(i + 1) * n, :] + ca.reshape(stacks[i] @ beta, n, n) for i in range(N)]
    for i, rw in enumerate(rows):
        BU.append(B[:, rw].T @ U[i])
        Jr.append((er[i] - times_alpha_R @ eR[i] + ca.kron(Im, wl[i].T) @ eB)[rw, :]
                  - ZBl[i][:, rw].T @ (times_alpha_B @ eB))
    Ja = ca.vertcat(*Jr) + ca.vertcat(*BU) @ ca.horzcat(A, B)
    K = ca.solve(Ja[:, n:], Ja[:, :n])
    Fh = ca.densify(A - B @ K)
    dA, dB, dQ, dl, dR, dr, dS = _split_data(Jd @ ca.vertcat(In, -K), n, m, N)
    # the n directions' matrices one under the other (or side by side, [X₁ … Xₙ])
    Delta = ca.densify(ca.reshape(dA - ca.kron(P.T, In) @ dB, n, n * n).T)    # [Δⱼᵀ]
    dBT = ca.reshape(dB, n, m * n).T                                         # [δBⱼᵀ]
    ZjF = [ca.reshape(Nz[i * n * n:(i + 1) * n * n, :] @ Fh, n, n * n).T @ F for i in range(N)]
    FZj = [_block_transposes(v, n) for v in ZjF]                               # [FᵀδZᵢⱼ]
    rhs = []
    for i, rw in enumerate(rows):                          # rowsᵢ of G δPⱼ, side by side
        side = (ca.reshape(dS[i], m, n * n) - ca.reshape(ca.kron(P.T, Im) @ dR[i], m, n * n)
                + _block_transposes(dBT @ ZFl[i], m).T)
        rhs.append(side[rw, :] + (Delta @ ZBl[i][:, rw]).T + (FZj[i] @ B[:, rw]).T)
    dP = ca.solve(G, ca.vertcat(*rhs))                                       # [δP₁ … δPₙ]
    dZ, dz = [], []
    for i in range(N):
        terms = Delta @ ZFl[i] + dP.T @ Lam[i]                               # Δⱼᵀ ZᵢF + δPⱼᵀΛᵢ
        if dS[i].nnz():
            terms -= ca.reshape(dS[i], m, n * n).T @ P                        # − δSᵢⱼᵀ P
        stacked = terms + _block_transposes(terms, n) + FZj[i] @ F
        if dR[i].nnz():                                                       # PᵀδRᵢⱼP
            stacked += _block_transposes(ca.reshape(dR[i], m, m * n).T @ P, m) @ P
        dZ.append(dQ[i] + ca.reshape(stacked.T, n * n, n))
        dz.append(dl[i] + P.T @ (times_alpha_R @ dR[i] - dr[i]) - ca.kron(In, alpha.T) @ dS[i]
                  + ca.reshape(Delta @ wl[i], n, n) - ZFl[i].T @ (times_alpha_B @ dB)
                  + ca.reshape(dP.T @ g[i], n, n) + F.T @ (U[i] @ Fh))
    terms = [stage_terms(P, alpha, Ql[i], ll[i], Rl[i], rl[i], Sl[i]) for i in range(N)]
    Zo = ca.horzcat(*(C + F.T @ ZFl[i] for i, (C, _) in enumerate(terms)))
    zo = ca.horzcat(*(c + F.T @ wl[i] for i, (_, c) in enumerate(terms)))
    return ca.Function(f"{name}_tangent_step", [Zs, zs, Nz, Mz, xs, us, ps, ks, es],
                       [ca.densify(v) for v in (Zo, zo, ca.vertcat(*dZ), ca.vertcat(*dz), K.T,
                                                Fh.T, alpha)])


def _rows(sizes) -> list[slice]:
    starts = np.cumsum([0, *sizes])
    return [slice(int(a), int(b)) for a, b in zip(starts[:-1], starts[1:])]


def _blocks(M, N: int, w: int) -> list:
    """The N blocks of width w of M, side by side."""
    return [M[:, i * w:(i + 1) * w] for i in range(N)]


def _block_transposes(X: ca.MX, r: int) -> ca.MX:
    """[X₁ᵀ; …; X_kᵀ] of [X₁; …; X_k] (blocks of r rows, one under the other), by one gather."""
    X = ca.densify(X)
    k, c = X.shape[0] // r, X.shape[1]
    order = [j * r + a + k * r * b for a in range(r) for j in range(k) for b in range(c)]
    return ca.reshape(X.nz[order], k * c, r)


def _nominal_step(name, x, u, p, kappa, eps, value, lq_data, sizes) -> ca.Function:
    """(Z, ζ, x, u, p, κ, ε) → the LQ data A, B, [Qᵢ], [lᵢ], [Rᵢ], [rᵢ], [Sᵢ] (structurally sparse,
    each list side by side), [ZᵢB], the players' stacked conditions G and the gains P, α: the
    SX part of the Riccati step at the nominal (the rest, dense products, is the MX step's)."""
    Z, zeta = value
    n, N = x.numel(), len(sizes)
    A, B, Q, l, R, r, S = lq_data
    Zl, zl = [Z[:, i * n:(i + 1) * n] for i in range(N)], [zeta[:, i] for i in range(N)]
    ZB = value_products(Zl, B)
    G, _ = first_order_conditions(ZB, zl, A, B, R, r, S, tuple(sizes))
    P, alpha = coupled_gains(ZB, zl, A, B, R, r, S, tuple(sizes))
    outs = [A, B, *(ca.horzcat(*Ms) for Ms in (Q, l, R, r, S)), ca.densify(ca.horzcat(*ZB)),
            *(ca.densify(v) for v in (G, P, alpha))]
    return ca.Function(f"{name}_tangent_nominal", [Z, zeta, x, u, p, kappa, eps], outs)


def _data_jacobian(name, x, u, p, kappa, eps, lq_data) -> ca.Function:
    """(x, u, p, κ, ε) → the Jacobian in (x, u) of the LQ data [vec A, vec B, vec Qᵢ …, lᵢ …,
    vec Rᵢ …, rᵢ …, vec Sᵢ …] (structurally sparse: the third derivatives of f and the costs)."""
    A, B, Q, l, R, r, S = lq_data
    data = ca.vertcat(*(ca.vec(M) for M in (A, B, *Q, *l, *R, *r, *S)))
    return ca.Function(f"{name}_tangent_data", [x, u, p, kappa, eps],
                       [ca.jacobian(data, ca.vertcat(x, u))])


def _split_data(dD, n: int, m: int, N: int):
    """The rows of :func:`_data_jacobian` (times directions): δA, δB, [δQᵢ], [δlᵢ], [δRᵢ],
    [δrᵢ], [δSᵢ] (each matrix column-wise vec, one column per direction)."""
    sizes = [n * n, n * m] + [n * n] * N + [n] * N + [m * m] * N + [m] * N + [m * n] * N
    starts = np.cumsum([0, *sizes])
    parts = [dD[int(a):int(b), :] for a, b in zip(starts[:-1], starts[1:])]
    return (parts[0], parts[1], *(parts[2 + k * N:2 + (k + 1) * N] for k in range(5)))


def tangent_terminal(name: str, x: ca.SX, kappa: ca.SX, eps: ca.SX, terminal: ca.Function
                     ) -> ca.Function:
    """(x_T, κ, ε) → (Z_T, ζ_T, 𝒩_T, M_T): the terminal value and its derivative in x_T."""
    ZT, zT = terminal(x, kappa, eps)
    return ca.Function(f"{name}_tangent_terminal", [x, kappa, eps],
                       [ZT, zT, ca.densify(ca.jacobian(ca.vec(ZT), x)),
                        ca.densify(ca.jacobian(ca.vec(zT), x))])


def tangent_forward(name: str, step: ca.Function, horizon: int, n: int, m: int) -> ca.Function:
    """(K̂ᵀ, F̂ᵀ) of every knot, side by side in forward time → (∂X̄/∂x₀, ∂Ū/∂x₀) in the numpy
    layout (T+1, n, n), (T, m, n): the forward sweep δx_{t+1} = F̂_t δx_t, δu_t = −K̂_t δx_t
    from δx₀ = I (its products SX or MX as ``step`` is)."""
    T = horizon
    kind = ca.SX if step.is_a("SXFunction") else ca.MX     # the step's: MX products are C loops
    Xi, Kf, Ff = kind.sym("Xi", n, n), kind.sym("Kt", n, m), kind.sym("Ft", n, n)
    forward = ca.Function(f"{name}_tangent_forward_step", [Xi, Kf, Ff], [Xi @ Ff, -(Xi @ Kf)])
    Kt, Ft = ca.MX.sym("Kt", n, T * m), ca.MX.sym("Ft", n, T * n)
    dX, dU = forward.mapaccum("tangent_forward", T)(ca.MX.eye(n), Kt, Ft)
    return ca.Function(f"{name}_tangent_forward", [Kt, Ft],
                       [ca.densify(v) for v in (ca.horzcat(ca.MX.eye(n), dX), dU)])


class TangentSweep:
    """(X, U, Pm, κ, ε) → :class:`Tangent`: the backward sweep of the ``step`` evaluator from
    the ``terminal`` one, as a loop over the knots (two calls of the step bound once to two sets
    of value buffers, alternately: nothing but x_t, u_t, p_t and the feedback is copied), then
    the ``forward`` sweep of its feedback (:func:`tangent_forward`). Interpreted or compiled as
    its evaluators are; the same numbers either way."""

    def __init__(self, step, terminal, forward, horizon: int, n: int, m: int, n_p: int,
                 n_k: int, N: int):
        self.horizon, self.n, self.m = horizon, n, m
        self._lock = threading.Lock()
        value = [[np.empty(shape) for shape in ((N * n, n), (N, n), (n, N * n * n), (n, N * n))]
                 for _ in range(2)]
        self._x, self._u, self._p = np.empty(n), np.empty(m), np.empty(n_p)
        self._kappa, self._eps = np.empty(n_k), np.empty(2)
        self._K, self._F, self._alpha = np.empty((m, n)), np.empty((n, n)), np.empty(m)
        args = [self._x, self._u, self._p, self._kappa, self._eps]
        self._steps = [step.bind([*value[k], *args], [*value[1 - k], self._K, self._F,
                                                       self._alpha]) for k in range(2)]
        self._terminal = terminal.bind([self._x, self._kappa, self._eps], value[0])
        self._forward = forward

    def __call__(self, X, U, Pm, kappa, eps) -> Tangent:
        T, n, m = self.horizon, self.n, self.m
        out = Tangent(np.empty((T + 1, n, n)), np.empty((T, m, n)), np.empty((T, m)))
        K, F = np.empty((T, m, n)), np.empty((T, n, n))
        with self._lock:
            self._kappa[:], self._eps[:] = kappa, eps
            self._x[:] = X[T]
            self._terminal()
            for k, t in enumerate(reversed(range(T))):
                self._x[:], self._u[:], self._p[:] = X[t], U[t], Pm[t]
                self._steps[k % 2]()
                K[t], F[t], out.alpha[t] = self._K, self._F, self._alpha
        self._forward([K, F], [out.dX, out.dU])
        return out
