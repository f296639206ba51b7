"""Open-loop Nash check: can any player lower its own cost by changing its own control sequence,
the others' sequences fixed?

For player i the others are frozen at their equilibrium controls ūʲ₀..ūʲ_{T−1} (numbers, not
laws: the open-loop information structure); what is left is a one-player problem in uⁱ, the
game's :class:`~.nash_check.UnilateralView` against the law u = ū with P = 0
(:func:`committed_sequences`), solved from the equilibrium controls by box iLQR as in
:mod:`.nash_check`. At a (local) open-loop Nash equilibrium no player gains: the relative gain
(Jⁱ_eq − Jⁱ_best)/max(1, |Jⁱ_eq|) is zero up to solver tolerance.

:func:`verify_open_loop_equilibrium` adds the first- and second-order conditions of the LQ game
about the equilibrium nominal (:func:`open_loop_conditions`): for every player i and step t the
gradient of its cost in its own control uⁱ_t, the other controls fixed (zero at a stationary
point), and the curvature of its cost in its whole own sequence: the pivots
Rᵢᵢ + BᵢᵀVᵢ_{t+1}Bᵢ of the Riccati recursion of player i's own LQ problem (the others fixed),
which are all positive definite exactly when the condensed Hessian ∂²Jᵢ/∂(uⁱ₀..uⁱ_{T−1})² is
(they are the pivots of its block LDLᵀ factorisation that eliminates uⁱ_{T−1} first).
"""

from __future__ import annotations

import numpy as np

from .policy import AffinePolicy
from .ilqr import ILQROptions
from .nash_check import (EquilibriumCheck, UnilateralGain, equilibrium_check, policy_evaluation,
                         unilateral_gains)
from .problem import ILQProblem


def committed_sequences(X: np.ndarray, U: np.ndarray) -> AffinePolicy:
    """The open-loop equilibrium's controls as fixed sequences: u_t = ū_t (P = 0) about (X, U)."""
    T, m = U.shape
    return AffinePolicy(np.array(X[:T], float), np.array(U, float), np.zeros((T, m, X.shape[1])))


def open_loop_unilateral_gains(game: ILQProblem, X: np.ndarray, U: np.ndarray, x0: np.ndarray,
                               options: ILQROptions | None = None, *,
                               directions: dict | None = None) -> list[UnilateralGain]:
    """Each player's best-response gain over its own control sequence, the others' sequences in
    U fixed (``directions`` as in :func:`.nash_check.unilateral_gains`)."""
    return unilateral_gains(game, committed_sequences(X, U), x0, options, directions=directions)


def open_loop_conditions(lq: dict, sizes) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Every player's own-control gradient (T, mᵢ) of its cost, all controls fixed (the policy
    evaluation of the law δu = 0: rᵢ,own + Bᵢᵀλᵢ_{t+1} with λᵢ ← lᵢ + Aᵀλᵢ), and the pivots
    (T, mᵢ, mᵢ) of its own LQ problem's Riccati recursion: Hₜ = Rᵢᵢ + BᵢᵀVBᵢ,
    Gₜ = Sᵢ,own + BᵢᵀVA, V ← Qᵢ + AᵀVA − GₜᵀHₜ⁻¹Gₜ from V_T = Qᵢ_T (a singular pivot is
    continued with a least-squares solve: the verdict is made there already)."""
    A, B, Q, R, S = (lq[k] for k in ("A", "B", "Q", "R", "S"))
    T, n, m = B.shape
    grads, _ = policy_evaluation(lq, np.zeros((T, m, n)), sizes)
    pivots = []
    for i, (start, mi) in enumerate(zip(np.cumsum([0] + list(sizes)), sizes)):
        own = slice(start, start + mi)
        H = np.empty((T, mi, mi))
        V = Q[T, i]
        for t in range(T - 1, -1, -1):
            BV = B[t][:, own].T @ V
            H[t] = R[t, i][own, own] + BV @ B[t][:, own]
            G = S[t, i][own] + BV @ A[t]
            try:
                K = np.linalg.solve(H[t], G)
            except np.linalg.LinAlgError:
                K = np.linalg.lstsq(H[t], G, rcond=None)[0]
            V = Q[t, i] + A[t].T @ V @ A[t] - G.T @ K
            V = 0.5 * (V + V.T)
        pivots.append(H)
    return grads, pivots


def verify_open_loop_equilibrium(game: ILQProblem, x0: np.ndarray, X: np.ndarray, U: np.ndarray,
                                 *, tolerance: float = 1e-9,
                                 options: ILQROptions | None = None) -> EquilibriumCheck:
    """The conditions of the module docstring at the open-loop equilibrium nominal (X, U) (an
    evaluation independent of the solver's open-loop recursion); ``curvature`` holds the smallest
    eigenvalue of each pivot, ``gains`` the best responses over own sequences."""
    grads, H = open_loop_conditions(game.lq_approximation(X, U, game.zero_parameters()),
                                    game.control_sizes)
    return equilibrium_check(game, committed_sequences(X, U), x0, grads, H, tolerance, options)
