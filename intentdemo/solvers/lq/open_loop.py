"""Open-loop Nash equilibrium of a time-varying LQ game: the coupled open-loop Riccati recursion.

Başar & Olsder (Ch. 6) with linear terms, cost cross terms and a joint-control Rᵢ (players may be
coupled in the controls), on the LQ data of the feedback recursion (:mod:`.riccati`): in
deviation coordinates player i pays Σₜ ½δxᵀQᵢδx + lᵢᵀδx + ½δuᵀRᵢδu + rᵢᵀδu + δuᵀSᵢδx +
½δx_TᵀQᵢ_Tδx_T + lᵢ_Tᵀδx_T, δx⁺ = A δx + B δu, and commits to its own sequence δuⁱ₀..δuⁱ_{T−1}
from δx₀. Pontryagin for player i, the others' sequences fixed (costate λᵢ):

    λᵢ_T = Qᵢ_T δx_T + lᵢ_T,   λᵢ_t = Qᵢδx_t + lᵢ + Sᵢᵀδu_t + Aᵀλᵢ_{t+1},
    0 = rows(i) of (Rᵢδu_t + rᵢ + Sᵢδx_t + Bᵀλᵢ_{t+1}).

With the costate map λᵢ_{t+1} = Mᵢδx_{t+1} + mᵢ (Mᵢ not symmetric in general) the stacked
first-order conditions of a step are the feedback recursion's coupled system with Mᵢ in place
of Zᵢ,

    Σ_rows(i) (Rᵢ + BᵀMᵢB) δu = −(Sᵢ + BᵀMᵢA) δx − (rᵢ + Bᵀmᵢ)   ⇒   δu = −P δx − α,

and with F = A − BP, β = −Bα the costate map propagates as

    Mᵢ ← Qᵢ − SᵢᵀP + AᵀMᵢF,    mᵢ ← lᵢ − Sᵢᵀα + Aᵀ(mᵢ + Mᵢβ).

(The feedback recursion has Fᵀ where this has Aᵀ, and PᵀRᵢP − PᵀSᵢ more: in feedback each
player's value sees the others' laws react to δx; open loop their controls are fixed numbers.)
The sweep eliminates the stacked conditions of all players step by step from t = T − 1: where
the coupled matrix of a step t is singular, the subgames from t have no unique open-loop
equilibrium (for some states none, for others a continuum), and the solve raises a
:class:`~intentdemo.errors.SolverError` naming t (:func:`check_open_loop_gains`):
:func:`lq_open_loop_nash` tests every step's condition number, the fused backward pass of
``ILQProblem.open_loop_nash`` and iLQGames (like the feedback one) the finiteness of the gains.
The stacked conditions are necessary; they make an equilibrium when each player's own problem is
convex, which :mod:`.open_loop_check` tests (each player's condensed own-control Hessian
positive definite).

**The policy of an OLNE.** The equilibrium is returned in the affine form consumers use,
u = ū − P(x − x̄) (:class:`~intentdemo.policy.AffinePolicy`), with P the *feedback realisation*
of the open-loop equilibrium, not P = 0. Its rollout from x₀ is the open-loop sequence exactly
(on the nominal x = x̄, u = ū). Off the nominal, u = ū − P(x − x̄) is the open-loop equilibrium
of the subgame from (t, x) (P and α do not depend on the initial state, so the equilibria of all
subgames share them): a player who is pushed off the path re-commits as the open-loop model
says, and the columns of P belonging to θ in a game over x̃ = (x, θ) are the derivative of the
OLNE's controls in θ (−P_θ, exact for LQ games), which P = 0 would silently set to zero. It is
*not* a feedback Nash law: checks of an OLNE freeze the others' control *sequences*, not their
laws (:mod:`.open_loop_check`). The iLQGames rollout uses the same realisation (ε scales α).

One backward step is an SX expression (:func:`open_loop_step`, built from the feedback
recursion's :func:`~.riccati.coupled_gains` and :func:`~.riccati.closed_loop`); the recursion is
that step ``mapaccum``-ed over the horizon (:func:`~.riccati.lq_recursion`); ``jit=True`` runs
the same Function as compiled C. ``ILQProblem`` fuses the step with the LQ approximation like the
feedback one (its compiled pieces: :meth:`~.problem.ILQProblem._backward_pieces`, the costate
maps propagated by :func:`~.kernels.open_loop_propagate_kernel`).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from ...io.errors import SolverError
from ..compiled import Evaluator
from .riccati import (Gains, breakdown_step, closed_loop, coupled_gains, lq_recursion,
                      solve_recursion)

#: :func:`lq_open_loop_nash` rejects a coupled matrix whose condition number exceeds this: its
#: solve has lost all but about 4 of the 16 digits (where the matrix is singular in exact
#: arithmetic, rounding leaves it invertible with gains ~1e16 that need not overflow)
MAX_CONDITION = 1e12


def costate_products(M, B) -> list:
    """[MᵢᵀB]: the products whose rows (BᵀMᵢ) enter player i's first-order condition (the
    coupled solve of :func:`~.riccati.coupled_gains` reads rows of BᵀZᵢ from columns of ZᵢB)."""
    return [Mi.T @ B for Mi in M]


def open_loop_gains(M, m, A, B, R, r, S, sizes):
    """(P, α, [MᵢB]) from every player's first-order condition on its own rows of u, given the
    costate maps (Mᵢ, mᵢ) of step t + 1 (:func:`costate_products`)."""
    P, alpha = coupled_gains(costate_products(M, B), m, A, B, R, r, S, sizes)
    return P, alpha, [Mi @ B for Mi in M]


def open_loop_stage_terms(P, alpha, Q, l, S):
    """Player i's stage terms of the costate map: Qᵢ − SᵢᵀP and lᵢ − Sᵢᵀα."""
    return Q - S.T @ P, l - S.T @ alpha


def open_loop_propagate(M, MB, m, A, beta, P, C, c):
    """Mᵢ⁻ = Cᵢ + Aᵀ(MᵢA − (MᵢB)P) and mᵢ⁻ = cᵢ + Aᵀ(mᵢ + Mᵢβ) (MB = MᵢB; the products are
    ordered so that SX skips the structural zeros of A)."""
    return C + A.T @ (M @ A - MB @ P), c + A.T @ (m + M @ beta)


def open_loop_step(M, m, A, B, Q, l, R, r, S, sizes):
    """One backward step (SX), the signature of :func:`~.riccati.riccati_step`: lists over
    players of Mᵢ, mᵢ, Qᵢ, lᵢ, Rᵢ, rᵢ, Sᵢ → (M⁻, m⁻, P, α)."""
    P, alpha, MB = open_loop_gains(M, m, A, B, R, r, S, sizes)
    _, beta = closed_loop(A, B, P, alpha)
    M_new, m_new = [], []
    for i in range(len(sizes)):
        C, c = open_loop_stage_terms(P, alpha, Q[i], l[i], S[i])
        Mi, mi = open_loop_propagate(M[i], MB[i], m[i], A, beta, P, C, c)
        M_new.append(Mi), m_new.append(mi)
    return M_new, m_new, P, alpha


@lru_cache(maxsize=64)
def open_loop_recursion(n: int, sizes: tuple[int, ...], horizon: int, jit: bool = False,
                        fast_math: bool = False) -> Evaluator:
    """The open-loop recursion as one Function on the numpy layout of ``lq_approximation``'s
    arrays: (A, B, Q, l, R, r, S) → (P, α, M_{0..T−1}, m_{0..T−1}) (M in the transposed layout:
    numpy's [t, i] is Mᵢᵀ, see :func:`lq_open_loop_nash`)."""
    return lq_recursion(open_loop_step, "open_loop", n, sizes, horizon, jit, fast_math)


def check_open_loop_gains(P: np.ndarray, alpha: np.ndarray, where: str = "",
                          condition: np.ndarray | None = None) -> None:
    """Raise a SolverError naming the step t where the open-loop recursion broke down: the latest
    t whose gains are not finite (:func:`~.riccati.breakdown_step`) or, given the coupled
    matrices' condition numbers (T,), whose condition exceeds :data:`MAX_CONDITION`."""
    bad = breakdown_step(P, alpha)
    if condition is not None:
        ill = np.flatnonzero(~(condition <= MAX_CONDITION))
        if ill.size and (bad is None or ill[-1] >= bad):
            t = int(ill[-1])
            raise SolverError(f"{where}the open-loop Nash recursion's coupled matrix of the "
                              "players' first-order conditions (rows of Rᵢ + BᵀMᵢB) at step "
                              f"t = {t} has "
                              f"condition number {condition[t]:.2e} > {MAX_CONDITION:.0e}: it is "
                              f"singular to working precision, so the subgames from t = {t} have "
                              "no unique open-loop Nash equilibrium")
    if bad is not None:
        raise SolverError(f"{where}the open-loop Nash recursion produced non-finite gains at step "
                          f"t = {bad}: the coupled matrix of the players' first-order conditions "
                          "(rows of Rᵢ + BᵀMᵢB) is singular or too ill-conditioned there, so the "
                          f"subgames from t = {bad} have no unique open-loop Nash equilibrium")


def coupled_condition(lq: dict, M: np.ndarray, sizes) -> np.ndarray:
    """The condition number (1-norm, (T,)) of every step's coupled matrix, the rows(i) of
    Rᵢ + BᵀMᵢB with the costate maps Mᵢ_{t+1} (M: (T+1, N, n, n)); inf where it is singular or
    not finite."""
    B = lq["B"]
    rows = np.repeat(np.arange(len(sizes)), sizes)            # the player owning each row of u
    full = lq["R"] + B.transpose(0, 2, 1)[:, None] @ M[1:] @ B[:, None]     # (T, N, m, m)
    K = full[:, rows, np.arange(len(rows))]                    # row k of player rows[k]'s matrix
    finite = np.isfinite(K).all(axis=(1, 2))
    out = np.full(len(K), np.inf)
    out[finite] = np.linalg.cond(K[finite], 1)
    return out


def lq_open_loop_nash(lq: dict, sizes: list[int], *, jit: bool | None = None,
                      fast_math: bool = False) -> Gains:
    """The OLNE of the LQ game given the arrays of ``lq_approximation`` (Rᵢ symmetric): its
    feedback realisation δu = −P δx − α and the costate maps λᵢ_t = Mᵢ_t δx_t + mᵢ_t, t = 0..T
    (in the ``Z``, ``zeta`` fields of :class:`~.riccati.Gains`); :func:`equilibrium_trajectory`
    rolls it out. A step whose coupled matrix is singular to working precision (condition number
    above :data:`MAX_CONDITION`, :func:`coupled_condition`) raises a SolverError naming it.
    ``jit`` compiles the recursion (default ``$INTENTDEMO_JIT``), ``fast_math`` with fused
    multiply-adds."""
    gains = solve_recursion(open_loop_recursion, lq, sizes, jit, fast_math)
    gains.Z[:-1] = gains.Z[:-1].swapaxes(-1, -2)     # numpy's [t, i] of the Function is Mᵢᵀ
    check_open_loop_gains(gains.P, gains.alpha, condition=coupled_condition(lq, gains.Z, sizes))
    return gains


def equilibrium_trajectory(lq: dict, gains: Gains, x0: np.ndarray
                           ) -> tuple[np.ndarray, np.ndarray]:
    """(δX (T+1, n), δU (T, m)): the LQ game's trajectory from δx₀ under δu = −P δx − α."""
    A, B = lq["A"], lq["B"]
    T, n, m = B.shape
    X, U = np.empty((T + 1, n)), np.empty((T, m))
    X[0] = x0
    for t in range(T):
        U[t] = -gains.P[t] @ X[t] - gains.alpha[t]
        X[t + 1] = A[t] @ X[t] + B[t] @ U[t]
    return X, U
