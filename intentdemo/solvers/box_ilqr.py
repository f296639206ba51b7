"""Control-limited iLQR (box-DDP; Tassa, Mansard & Todorov, ICRA 2014) for one player.

Minimises Σ_t c(x_t, u_t, p_t) + φ(x_T) subject to x⁺ = f(x, u, p) and u_lo ≤ u_t ≤ u_hi. Each
iteration takes the LQ approximation along the nominal (x̄, ū) (:meth:`ILQProblem.lq_approximation`)
and runs the backward pass in numpy, one step at a time:

    Qx = l + AᵀVx,  Qu = r + BᵀVx,  Qxx = Q + AᵀVxxA,  Quu = R + BᵀVxxB + μI,  Qux = S + BᵀVxxA,

    k = argmin_{u_lo − ū ≤ δu ≤ u_hi − ū} ½ δuᵀQuu δu + Quᵀδu     (a small box QP, :func:`box_qp`),

and with the free set f of that QP (the rows not held at a bound), the free-subspace gains
K_f = −Quu_ff⁻¹ Qux_f, K_c = 0 on the clamped rows; then

    Vx = Qx + KᵀQuu k + KᵀQu + Quxᵀk,   Vxx = Qxx + KᵀQuu K + KᵀQux + QuxᵀK.

The backward pass requires Quu_ff to be positive definite (a Cholesky factorisation): where it
is not, μ grows and the pass restarts, so every accepted direction is a descent direction even
on a problem that is not convex in u. The forward pass clamps u_t = clip(ū_t + εk_t + K_t(x_t − x̄_t))
and the first ε of 1, ½, ¼, … whose cost is lower is accepted (μ then shrinks). Stopping
criteria are those of :func:`.ilqr.solve_ilqr` (converged when the relative cost decrease is
below ``tolerance`` or max|k| below ``step_tolerance``) and one more: converged when the LQ
model's predicted relative decrease of the full step, −ΔV/max(1, |J|) with
ΔV = Σ_t kᵀQu + ½kᵀQuu k (at μ = 0), is below ``tolerance``: the step would not count either.

Without bounds this is plain iLQR with a positive-definiteness check; for an LQ problem with
bounds it converges to the bounded QP's solution. The returned law is u = clip(ū − P(x − x̄))
(:class:`ClippedPolicy`) with P = −K of the last backward pass; ``costates`` are ∇V_t = Vx_t.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..io.errors import SolverError
from ..io.log import summary
from .policy import AffinePolicy
from .ilqr import Direction, ILQROptions, ILQRResult, descend, start
from .problem import ILQProblem


@dataclass
class ClippedPolicy:
    """u_t(x) = clip(ū_t − P_t (x − x̄_t), lower, upper): an affine law held inside the box."""

    policy: AffinePolicy
    lower: np.ndarray
    upper: np.ndarray

    def __call__(self, t: int, x: np.ndarray) -> np.ndarray:
        return np.clip(self.policy(t, x), self.lower, self.upper)


def box_qp(H: np.ndarray, g: np.ndarray, lower: np.ndarray, upper: np.ndarray,
           x0: np.ndarray | None = None, max_iterations: int = 100, tolerance: float = 1e-13):
    """min ½xᵀHx + gᵀx s.t. lower ≤ x ≤ upper by projected Newton (Tassa et al. 2014, Alg. 3).

    Returns (x, free, L): the minimiser, the boolean free set (rows not held at an active bound)
    and the Cholesky factor of H on the free set; ``None`` when H is not positive definite on a
    free set the iteration visits."""
    try:                                   # the unconstrained minimiser, if inside the box
        L = np.linalg.cholesky(H)
    except np.linalg.LinAlgError:
        L = None
    if L is not None:
        x = -np.linalg.solve(L.T, np.linalg.solve(L, g))
        if np.all((x > lower) & (x < upper)):
            return x, np.ones(g.size, bool), L
        if g.size == 1:                    # one control: the clipped minimiser is the solution
            x = np.clip(x, lower, upper)
            return x, np.zeros(1, bool), np.zeros((0, 0))
    x = np.clip(np.zeros_like(g) if x0 is None else x0, lower, upper)
    value = 0.5 * x @ H @ x + g @ x
    free, L, old = np.ones(g.size, bool), None, None
    for _ in range(max_iterations):
        grad = g + H @ x
        clamped = ((x <= lower) & (grad > 0)) | ((x >= upper) & (grad < 0))
        free = ~clamped
        if not free.any():
            return x, free, np.zeros((0, 0))
        if L is None or not np.array_equal(free, old):
            try:
                L = np.linalg.cholesky(H[np.ix_(free, free)])
            except np.linalg.LinAlgError:
                return None
            old = free
        if np.linalg.norm(grad[free]) <= tolerance * max(1.0, np.linalg.norm(g)):
            break
        # Newton step on the free rows with the clamped ones held: x_f → −H_ff⁻¹(g_f + H_fc x_c)
        rhs = g[free] + H[np.ix_(free, clamped)] @ x[clamped]
        step = np.zeros_like(x)
        step[free] = -np.linalg.solve(L.T, np.linalg.solve(L, rhs)) - x[free]
        a, improved = 1.0, False
        for _ in range(30):                       # projected Armijo line search
            cand = np.clip(x + a * step, lower, upper)
            v = 0.5 * cand @ H @ cand + g @ cand
            if v - value <= 0.1 * (grad @ (cand - x)):
                improved = True
                break
            a *= 0.5
        if not improved:
            break
        done = value - v <= tolerance * max(1.0, abs(value))
        x, value = cand, v
        if done:
            break
    grad = g + H @ x
    free = ~(((x <= lower) & (grad > 0)) | ((x >= upper) & (grad < 0)))
    if not np.array_equal(free, old):
        try:
            L = np.linalg.cholesky(H[np.ix_(free, free)]) if free.any() else np.zeros((0, 0))
        except np.linalg.LinAlgError:
            return None
    return x, free, L


def backward_pass(lq: dict, U: np.ndarray, lower: np.ndarray, upper: np.ndarray, mu: float,
                  k_prev: np.ndarray | None):
    """(K, k, Vx, ΔV) of one control-limited backward pass, or None if some Quu_ff is not positive
    definite (see the module docstring); ΔV = Σ_t kᵀQu + ½kᵀQuu k is the LQ model's cost change of
    the full step (≤ 0)."""
    from scipy.linalg import lapack   # (scipy.linalg takes 0.3 s to import: not before a solve)
    A, B, Q, l, R, r, S = (lq[key] for key in ("A", "B", "Q", "l", "R", "r", "S"))
    T, n, m = B.shape
    K, k, Vx_all = np.zeros((T, m, n)), np.zeros((T, m)), np.zeros((T + 1, n))
    AB = np.concatenate([A, B], axis=2)               # [A B] and the stage blocks in (x, u):
    C = np.empty((T, n + m, n + m))                   # one product per step gives Qxx, Qux, Quu
    C[:, :n, :n], C[:, n:, n:], C[:, n:, :n] = Q[:T, 0], R[:, 0], S[:, 0]
    C[:, :n, n:] = S[:, 0].transpose(0, 2, 1)
    c = np.concatenate([l[:T, 0], r[:, 0]], axis=1)
    Vx, Vxx = l[T, 0].copy(), Q[T, 0].copy()
    Vx_all[T] = Vx
    eye = mu * np.eye(m)             # μ enters the QP and the gains, not the value update
    bounded = bool(np.isfinite(lower).any() or np.isfinite(upper).any())
    rhs = np.empty((m, 1 + n))                        # [Qu Qux], the right-hand sides of the gains
    dV = 0.0
    for t in range(T - 1, -1, -1):
        M = AB[t]
        Hq, g = C[t] + M.T @ (Vxx @ M), c[t] + M.T @ Vx
        Qxx, Qux, Quu, Qx, Qu = Hq[:n, :n], Hq[n:, :n], Hq[n:, n:], g[:n], g[n:]
        H = Quu + eye if mu else Quu
        chol, info = lapack.dpotrf(H, lower=1)   # Cholesky: info > 0 unless positive definite
        inside = info == 0
        if inside:                   # the unconstrained step and gains, if it lies in the box
            rhs[:, 0], rhs[:, 1:] = Qu, Qux
            sol = lapack.dpotrs(chol, rhs, lower=1)[0]
            inside = not bounded or bool(np.all((U[t] - sol[:, 0] > lower)
                                                & (U[t] - sol[:, 0] < upper)))
        if inside:
            k[t], K[t] = -sol[:, 0], -sol[:, 1:]
        else:
            qp = box_qp(H, Qu, lower - U[t], upper - U[t], None if k_prev is None else k_prev[t])
            if qp is None:
                return None
            k[t], free, L = qp
            K[t] = 0.0
            if free.any():
                K[t][free] = -np.linalg.solve(L.T, np.linalg.solve(L, Qux[free]))
        Kt, kt = K[t], k[t]
        Quu_k = Quu @ kt
        dV += kt @ (Qu + 0.5 * Quu_k)
        Vx = Qx + Kt.T @ (Quu_k + Qu) + Qux.T @ kt
        Vxx = Qxx + Kt.T @ (Quu @ Kt + Qux) + Qux.T @ Kt
        Vxx = 0.5 * (Vxx + Vxx.T)
        Vx_all[t] = Vx
    return K, k, Vx_all, dV


def solve_box_ilqr(problem: ILQProblem, x0: np.ndarray, *, params: np.ndarray | None = None,
                   init=None, options: ILQROptions | None = None, lower=None,
                   upper=None) -> ILQRResult:
    """Minimise the problem's single cost from x₀ with u_lo ≤ u_t ≤ u_hi (default unbounded), in
    the convention of :mod:`.result`; the result's ``policy`` is the unclipped affine law (wrap it
    in :class:`ClippedPolicy` to execute it) and its ``costates`` are ∇V_t at the nominal."""
    m = problem.m
    lo = np.full(m, -np.inf) if lower is None else np.broadcast_to(np.asarray(lower, float), (m,))
    hi = np.full(m, np.inf) if upper is None else np.broadcast_to(np.asarray(upper, float), (m,))
    if np.any(lo > hi):
        raise SolverError(f"{problem.name}: control bounds have lower > upper ({lo} > {hi})")
    bounds = dict(lower=lo, upper=hi) if np.isfinite(lo).any() or np.isfinite(hi).any() else {}
    setup = start(problem, x0, params=params, init=init, options=options, solver="solve_box_ilqr",
              logger="box_ilqr", title="box-iLQR", bounds=bounds)

    def box(lq, U, mu, previous):
        """:func:`backward_pass` as a :class:`.ilqr.Direction` (P = −K, α = −k)."""
        gains = backward_pass(lq, U, lo, hi, mu, None if previous is None else -previous.alpha)
        if gains is None:
            return None
        K, k, Vx, dV = gains
        return Direction(-K, -k, Vx, dV)

    run = descend(problem, x0, setup.X, setup.U, setup.params, setup.opt, box, setup.table, bounds=bounds)
    if run.direction is None:
        raise SolverError(f"{problem.name}: box-constrained iLQR could not compute a feedback law "
                          f"({run.reason}): the control Hessian is not positive definite")
    summary(setup.log, f"box-iLQR {problem.name}", run.reason, time.perf_counter() - setup.t0)
    return run.result(setup.t0)
