"""Feedback Nash equilibrium of a time-varying LQ game: the coupled Riccati recursion.

Başar & Olsder (Cor. 6.1) with linear terms and cost cross terms. In deviation coordinates
(δx, δu) player i's stage cost is ½δxᵀQᵢδx + lᵢᵀδx + ½δuᵀRᵢδu + rᵢᵀδu + δuᵀSᵢδx (u is the joint
control, so Rᵢ may couple players) and the dynamics are δx⁺ = A δx + B δu. With value
Vᵢ_{t+1}(δx) = ½δxᵀZᵢδx + ζᵢᵀδx, every player i's first-order condition on its own rows gives

    Σ_rows(i) (Rᵢ + BᵀZᵢB) δu = −(Sᵢ + BᵀZᵢA) δx − (rᵢ + Bᵀζᵢ)   ⇒   δu = −P δx − α,

and with F = A − BP, β = −Bα:

    Zᵢ ← Qᵢ + PᵀRᵢP − SᵢᵀP − PᵀSᵢ + FᵀZᵢF,
    ζᵢ ← lᵢ + PᵀRᵢα − Pᵀrᵢ − Sᵢᵀα + Fᵀ(ζᵢ + Zᵢβ).

With one player this is the time-varying LQR. One backward step is an SX Function; the whole
recursion is that step ``mapaccum``-ed over the horizon, built once per problem size.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from ..errors import SolverError


@dataclass
class LQSolution:
    """Gains of δuₜ = −Pₜ δxₜ − αₜ and the value data Zₜ, ζₜ of every player (t = 0..T)."""

    P: np.ndarray      # (T, m, n)
    alpha: np.ndarray  # (T, m)
    Z: np.ndarray      # (T+1, N, n, n)
    zeta: np.ndarray   # (T+1, N, n)


@lru_cache(maxsize=64)
def _riccati_step(n: int, sizes: tuple[int, ...]) -> ca.Function:
    N, m = len(sizes), sum(sizes)
    Z, zeta = ca.SX.sym("Z", n, N * n), ca.SX.sym("zeta", n, N)
    A, B = ca.SX.sym("A", n, n), ca.SX.sym("B", n, m)
    Q, l = ca.SX.sym("Q", n, N * n), ca.SX.sym("l", n, N)
    R, r, S = ca.SX.sym("R", m, N * m), ca.SX.sym("r", m, N), ca.SX.sym("S", m, N * n)
    rows_S, rows_Y = [], []
    start = 0
    blk = lambda M, i, w: M[:, i * w:(i + 1) * w]  # noqa: E731  (player i's block)
    for i, mi in enumerate(sizes):
        Zi, zi = blk(Z, i, n), zeta[:, i]
        Huu = blk(R, i, m) + B.T @ Zi @ B
        Hux = blk(S, i, n) + B.T @ Zi @ A
        hu = r[:, i] + B.T @ zi
        rows_S.append(Huu[start:start + mi, :])
        rows_Y.append(ca.horzcat(Hux[start:start + mi, :], hu[start:start + mi]))
        start += mi
    sol = ca.solve(ca.vertcat(*rows_S), ca.vertcat(*rows_Y))
    P, alpha = sol[:, :n], sol[:, n]
    F, beta = A - B @ P, -B @ alpha
    Z_new, zeta_new = [], []
    for i in range(N):
        Zi, zi, Ri, Si = blk(Z, i, n), zeta[:, i], blk(R, i, m), blk(S, i, n)
        Zn = blk(Q, i, n) + P.T @ Ri @ P - Si.T @ P - P.T @ Si + F.T @ Zi @ F
        Z_new.append(0.5 * (Zn + Zn.T))
        zeta_new.append(l[:, i] + P.T @ Ri @ alpha - P.T @ r[:, i] - Si.T @ alpha
                        + F.T @ (zi + Zi @ beta))
    return ca.Function("riccati_step", [Z, zeta, A, B, Q, l, R, r, S],
                       [ca.horzcat(*Z_new), ca.horzcat(*zeta_new), P, alpha],
                       ["Z", "zeta", "A", "B", "Q", "l", "R", "r", "S"],
                       ["Z_prev", "zeta_prev", "P", "alpha"])


@lru_cache(maxsize=64)
def riccati_recursion(n: int, sizes: tuple[int, ...], horizon: int) -> ca.Function:
    """The backward recursion over ``horizon`` steps as one CasADi Function (data in reverse time)."""
    return _riccati_step(n, sizes).mapaccum("riccati", horizon, 2)


def _blocks(M: np.ndarray) -> np.ndarray:
    """(T, N, a, b) → (a, T·N·b): CasADi's horizontal layout, time reversed (backward pass)."""
    T, N, a, b = M.shape
    return M[::-1].transpose(2, 0, 1, 3).reshape(a, T * N * b)


def lq_feedback_nash(lq: dict, sizes: list[int]) -> LQSolution:
    """Solve the LQ game (or LQR when len(sizes) == 1) given the arrays of ``lq_approximation``."""
    A, B, Q, l, R, r, S = (lq[k] for k in ("A", "B", "Q", "l", "R", "r", "S"))
    T, n, m = B.shape
    N = len(sizes)
    rec = riccati_recursion(n, tuple(sizes), T)
    Zs, zetas, P, alpha = rec(
        Q[T].transpose(1, 0, 2).reshape(n, N * n), l[T].T,
        _blocks(A[:, None]), _blocks(B[:, None]), _blocks(Q[:T]),
        l[:T][::-1].transpose(2, 0, 1).reshape(n, T * N), _blocks(R),
        r[::-1].transpose(2, 0, 1).reshape(m, T * N), _blocks(S))
    P = np.asarray(P).reshape(m, T, n).transpose(1, 0, 2)[::-1]
    alpha = np.asarray(alpha).T[::-1]
    if not (np.all(np.isfinite(P)) and np.all(np.isfinite(alpha))):
        bad = int(np.argmax(~np.isfinite(P).all(axis=(1, 2)) | ~np.isfinite(alpha).all(axis=1)))
        raise SolverError(f"the feedback-Nash Riccati recursion produced non-finite gains at step "
                          f"t = {bad} (singular coupled matrix: a player's control Hessian "
                          "R + BᵀZB is not positive definite there)")
    Z = np.asarray(Zs).reshape(n, T, N, n).transpose(1, 2, 0, 3)[::-1]
    zeta = np.asarray(zetas).reshape(n, T, N).transpose(1, 2, 0)[::-1]
    return LQSolution(np.ascontiguousarray(P), np.ascontiguousarray(alpha),
                      np.concatenate([Z, Q[T][None]]), np.concatenate([zeta, l[T][None]]))
