"""Feedback Nash equilibrium of a time-varying LQ game: the coupled Riccati recursion.

Başar & Olsder (Cor. 6.1) with linear terms and cost cross terms. In deviation coordinates
(δx, δu) player i's stage cost is ½δxᵀQᵢδx + lᵢᵀδx + ½δuᵀRᵢδu + rᵢᵀδu + δuᵀSᵢδx (u is the joint
control, so Rᵢ may couple players) and the dynamics are δx⁺ = A δx + B δu. With value
Vᵢ_{t+1}(δx) = ½δxᵀZᵢδx + ζᵢᵀδx, every player i's first-order condition on its own rows gives

    Σ_rows(i) (Rᵢ + BᵀZᵢB) δu = −(Sᵢ + BᵀZᵢA) δx − (rᵢ + Bᵀζᵢ)   ⇒   δu = −P δx − α,

and with F = A − BP, β = −Bα:

    Zᵢ ← Qᵢ + PᵀRᵢP − SᵢᵀP − PᵀSᵢ + FᵀZᵢF,
    ζᵢ ← lᵢ + PᵀRᵢα − Pᵀrᵢ − Sᵢᵀα + Fᵀ(ζᵢ + Zᵢβ).

With one player this is the time-varying LQR. One backward step is an SX expression
(:func:`riccati_step`); the recursion is that step ``mapaccum``-ed over the horizon, built once
per problem size, and called on the numpy arrays in place (see :mod:`.compiled` for the data
layout). ``jit=True`` runs the same Function as compiled C.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from ...io.errors import SolverError
from ..compiled import Evaluator, contiguous, evaluator, function_plan, jit_default, library_plan


@dataclass
class Gains:
    """Feedback-Nash gains of δuₜ = −Pₜ δxₜ − αₜ and, where the solve returns them
    (:func:`lq_feedback_nash`), the value data Zₜ, ζₜ of every player (t = 0..T); the fused
    backward pass of ``ILQProblem.feedback_nash`` keeps only the gains (Z, ζ None). From
    :func:`~.open_loop.lq_open_loop_nash`: the feedback realisation of the open-loop equilibrium
    and its costate maps Mᵢₜ, mᵢₜ in Z, ζ."""

    P: np.ndarray                   # (T, m, n)
    alpha: np.ndarray               # (T, m)
    Z: np.ndarray | None = None     # (T+1, N, n, n)
    zeta: np.ndarray | None = None  # (T+1, N, n)


def riccati_step(Z, zeta, A, B, Q, l, R, r, S, sizes):
    """One backward step (SX): lists over players of Zᵢ, ζᵢ, Qᵢ, lᵢ, Rᵢ, rᵢ, Sᵢ → (Z⁻, ζ⁻, P, α).

    Zᵢ and Rᵢ are symmetric. The step is three pieces (the compiled backward pass evaluates them
    as separate functions): :func:`coupled_gains`, each player's stage terms
    (:func:`stage_terms`) and the propagation of its value through the closed loop
    (:func:`propagate`).
    """
    ZB = value_products(Z, B)
    P, alpha = coupled_gains(ZB, zeta, A, B, R, r, S, sizes)
    F, beta = closed_loop(A, B, P, alpha)
    Z_new, zeta_new = [], []
    for i in range(len(sizes)):
        C, c = stage_terms(P, alpha, Q[i], l[i], R[i], r[i], S[i])
        Zi, zi = propagate(Z[i], ZB[i], zeta[i], A, F, beta, P, C, c)
        Z_new.append(Zi), zeta_new.append(zi)
    return Z_new, zeta_new, P, alpha


def value_products(Z, B) -> list:
    """[ZᵢB]: the products whose rows (BᵀZᵢ, Zᵢ symmetric) enter player i's first-order
    condition."""
    return [z @ B for z in Z]


def coupled_gains(ZB, zeta, A, B, R, r, S, sizes):
    """(P, α) from every player's first-order condition on its own rows of u (ZBᵢ = ZᵢB)."""
    n = A.shape[0]
    sol = ca.solve(*first_order_conditions(ZB, zeta, A, B, R, r, S, sizes))
    return sol[:, :n], sol[:, n]


def first_order_conditions(ZB, zeta, A, B, R, r, S, sizes):
    """The players' first-order conditions stacked, G [P, α] = [Y, h]: player i's rows are
    (Rᵢ + BᵀZᵢB)[rows(i), :] in G and (Sᵢ + BᵀZᵢA, rᵢ + Bᵀζᵢ)[rows(i)] in [Y, h]."""
    rows_S, rows_Y, start = [], [], 0
    for i, mi in enumerate(sizes):
        rows = slice(start, start + mi)
        BZ = ZB[i][:, rows].T
        rows_S.append(R[i][rows, :] + BZ @ B)
        rows_Y.append(ca.horzcat(S[i][rows, :] + BZ @ A, r[i][rows] + B[:, rows].T @ zeta[i]))
        start += mi
    return ca.vertcat(*rows_S), ca.vertcat(*rows_Y)


def closed_loop(A, B, P, alpha):
    """F = A − BP and β = −Bα: δx⁺ = F δx + β under δu = −P δx − α."""
    return A - B @ P, -B @ alpha


def stage_terms(P, alpha, Q, l, R, r, S):
    """Player i's stage cost under the gains: Qᵢ + PᵀRᵢP − SᵢᵀP − PᵀSᵢ and lᵢ + PᵀRᵢα − Pᵀrᵢ − Sᵢᵀα."""
    PS = P.T @ S
    return Q + gram(P, R @ P) - (PS + PS.T), l + P.T @ (R @ alpha - r) - S.T @ alpha


def propagate(Z, ZB, zeta, A, F, beta, P, C, c):
    """Z⁻ = C + FᵀZF and ζ⁻ = c + Fᵀ(ζ + Zβ) (ZB = Z·B). Products are ordered so that SX skips
    the structural zeros of A and B: ZF = ZA − (ZB)P, and FᵀZF is formed from its upper
    triangle (:func:`gram`)."""
    return C + gram(F, Z @ A - ZB @ P), c + F.T @ (zeta + Z @ beta)


def gram(X, Y):
    """XᵀY for a product known to be symmetric (Y = MX, M symmetric): the upper triangle is
    computed and mirrored, which halves the work of FᵀZF and makes Z exactly symmetric. MX
    operands (the fixed-point tangent, :mod:`.tangent`) get the plain product: MX sees matrices,
    not their entries."""
    if isinstance(X, ca.MX):
        return X.T @ Y
    n = X.shape[1]
    out = ca.SX(n, n)
    for j in range(n):
        for k in range(j, n):
            out[j, k] = out[k, j] = ca.dot(X[:, j], Y[:, k])
    return out


def blocks(M, N: int, w: int, transpose: bool = True) -> list:
    """Split an a × (N·w) matrix into N blocks (transposed: numpy C-order slices, see module doc)."""
    return [M[:, i * w:(i + 1) * w].T if transpose else M[:, i * w:(i + 1) * w] for i in range(N)]


def value_symbols(n: int, N: int):
    """Symbols of the accumulated value (Z: n × N·n, ζ: n × N) and their per-player lists."""
    Z, zeta = ca.SX.sym("Z", n, N * n), ca.SX.sym("zeta", n, N)
    return Z, zeta, blocks(Z, N, n, transpose=False), [zeta[:, i] for i in range(N)]


def reverse_columns(M: ca.MX, width: int) -> ca.MX:
    """Reverse the order of the width-column blocks of M (time reversal for the backward pass)."""
    k = M.shape[1] // width
    idx = [b * width + c for b in reversed(range(k)) for c in range(width)]
    return M[:, idx]


def finalize(f: ca.Function, jit, fast_math: bool = False) -> Evaluator:
    """The in-place evaluator of ``f``: compiled to C first when ``jit``, on the way there when
    ``jit`` is :data:`~.compiled.BACKGROUND` (:func:`~.compiled.evaluator`)."""
    return evaluator(lambda: f, jit, lambda: function_plan(f, fast_math), fast_math)


@lru_cache(maxsize=64)
def riccati_recursion(n: int, sizes: tuple[int, ...], horizon: int, jit: bool = False,
                      fast_math: bool = False) -> Evaluator:
    """The recursion as one Function on the numpy layout of ``lq_approximation``'s arrays:
    (A, B, Q, l, R, r, S) → (P, α, Z_{0..T−1}, ζ_{0..T−1}) (:func:`lq_recursion` of
    :func:`riccati_step`).

    Compiled (``jit``), it is one library of :func:`~.compiled.compile_library`: its dense step
    is tens of thousands of statements (942 kB of C for platooning's 17-state demonstration),
    compiled in chunks in parallel. Measured: that LQR compiles in 3.6 instead of 11.7 s and
    runs as fast (0.28–0.30 vs 0.30–0.32 ms); the three-player unicycle-size game (n = 12,
    T = 99) in 11.5 instead of 31 s, but runs 15 % slower (1.50 vs 1.31 ms), the price of the
    chunks handing their variables over through memory."""
    return lq_recursion(riccati_step, "riccati", n, sizes, horizon, jit, fast_math)


def lq_recursion(step, tag: str, n: int, sizes: tuple[int, ...], horizon: int, jit: bool,
                 fast_math: bool) -> Evaluator:
    """A backward recursion over the horizon on the numpy layout of ``lq_approximation``'s
    arrays, (A, B, Q, l, R, r, S) → (P, α, Z_{0..T−1}, ζ_{0..T−1}), from the terminal value
    (Q_T, l_T): ``step`` (the signature of :func:`riccati_step`) ``mapaccum``-ed, its Functions
    named after ``tag``."""
    N, m, T = len(sizes), sum(sizes), horizon
    Z, zeta, Zl, zl = value_symbols(n, N)
    At, Bt = ca.SX.sym("A", n, n), ca.SX.sym("B", m, n)
    Qt, l = ca.SX.sym("Q", n, N * n), ca.SX.sym("l", n, N)
    Rt, r, St = ca.SX.sym("R", m, N * m), ca.SX.sym("r", m, N), ca.SX.sym("S", n, N * m)
    Zn, zn, P, alpha = step(Zl, zl, At.T, Bt.T, blocks(Qt, N, n), [l[:, i] for i in range(N)],
                            blocks(Rt, N, m), [r[:, i] for i in range(N)], blocks(St, N, m), sizes)
    one = ca.Function(f"{tag}_step", [Z, zeta, At, Bt, Qt, l, Rt, r, St],
                      [ca.horzcat(*Zn), ca.horzcat(*zn), P.T, alpha])
    acc = one.mapaccum(f"{tag}_acc", T, 2)
    A, B = ca.MX.sym("A", n, T * n), ca.MX.sym("B", m, T * n)
    Q, lq = ca.MX.sym("Q", n, (T + 1) * N * n), ca.MX.sym("l", n, (T + 1) * N)
    R, rq, S = ca.MX.sym("R", m, T * N * m), ca.MX.sym("r", m, T * N), ca.MX.sym("S", n, T * N * m)
    Zs, zs, Ps, alphas = acc(Q[:, T * N * n:], lq[:, T * N:], reverse_columns(A, n),
                             reverse_columns(B, n), reverse_columns(Q[:, :T * N * n], N * n),
                             reverse_columns(lq[:, :T * N], N), reverse_columns(R, N * m),
                             reverse_columns(rq, N), reverse_columns(S, N * m))
    f = ca.Function(f"{tag}_{n}_{'_'.join(map(str, sizes))}_{T}", [A, B, Q, lq, R, rq, S],
                    [reverse_columns(Ps, m), reverse_columns(alphas, 1), reverse_columns(Zs, N * n),
                     reverse_columns(zs, N)])
    return evaluator(lambda: f, jit, lambda: library_plan([f], fast_math), fast_math)


def solve_recursion(recursion, lq: dict, sizes: list[int], jit: bool | None,
                    fast_math: bool) -> Gains:
    """Run ``recursion`` (:func:`riccati_recursion` or one like it) on the arrays of
    ``lq_approximation``: gains and value data, not checked (:func:`breakdown_step`)."""
    A, B, Q, l, R, r, S = (contiguous(lq[k]) for k in ("A", "B", "Q", "l", "R", "r", "S"))
    T, n, m = B.shape
    N = len(sizes)
    P, alpha = np.empty((T, m, n)), np.empty((T, m))
    Z, zeta = np.empty((T + 1, N, n, n)), np.empty((T + 1, N, n))
    jit = jit_default() if jit is None else jit
    recursion(n, tuple(sizes), T, jit, fast_math)([A, B, Q, l, R, r, S],
                                                  [P, alpha, Z[:T], zeta[:T]])
    Z[T], zeta[T] = Q[T], l[T]
    return Gains(P, alpha, Z, zeta)


def breakdown_step(P: np.ndarray, alpha: np.ndarray) -> int | None:
    """The step t where a backward recursion broke down, or None: the latest t whose gains
    (Pₜ, αₜ) are not finite (the steps before it inherit the non-finite values)."""
    bad = ~np.isfinite(P).all(axis=(1, 2)) | ~np.isfinite(alpha).all(axis=1)
    return int(np.flatnonzero(bad)[-1]) if bad.any() else None


def check_gains(P: np.ndarray, alpha: np.ndarray, where: str = "") -> None:
    """Raise a SolverError naming the step t where the recursion broke down
    (:func:`breakdown_step`)."""
    bad = breakdown_step(P, alpha)
    if bad is not None:
        raise SolverError(f"{where}the feedback-Nash Riccati recursion produced non-finite gains at "
                          f"step t = {bad}: the coupled matrix of the players' first-order conditions "
                          "(rows of Rᵢ + BᵀZᵢB) is singular or too ill-conditioned to solve there")


def lq_feedback_nash(lq: dict, sizes: list[int], *, jit: bool | None = None,
                     fast_math: bool = False) -> Gains:
    """Solve the LQ game (or LQR when len(sizes) == 1) given the arrays of ``lq_approximation``
    (Rᵢ symmetric); ``jit`` compiles the recursion (default ``$INTENTDEMO_JIT``), ``fast_math``
    with fused multiply-adds."""
    gains = solve_recursion(riccati_recursion, lq, sizes, jit, fast_math)
    check_gains(gains.P, gains.alpha)
    return gains
