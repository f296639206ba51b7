"""An N-cost discrete-time problem x_{t+1} = f(x_t, u_t, p_t) and the compiled maps solvers use.

Both the complete-information game (state x̃ = (x, θ), N players) and player 1's demonstration
problem (state z = (x, θ̂², …, θ̂ᴺ, θ*), one player) are :class:`ILQProblem`s. ``p_t`` is a per-step
parameter vector (empty for the game; the uncertain players' policy data for the demonstration).

Every map is built once as a CasADi Function and evaluated over the whole horizon in one call
(``map`` for the LQ approximation and the costs, ``mapaccum`` for rollouts), so a solver iteration
does not loop over time steps in Python.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import casadi as ca
import numpy as np


def _stack(blocks):
    """Horizontally concatenate a list of matrices (CasADi data layout of stacked players)."""
    return ca.horzcat(*blocks) if blocks else ca.SX(0, 0)


@dataclass
class ILQProblem:
    """Dynamics f(x, u, p), stage costs cᵢ(x, u, p) and terminal costs φᵢ(x), i = 1..N.

    ``control_sizes`` partitions u into the players' controls (one entry for a single-player
    problem). ``horizon`` is T: controls u_0..u_{T−1}, states x_0..x_T.
    """

    x: ca.SX
    u: ca.SX
    p: ca.SX
    x_next: ca.SX
    stage_costs: list
    terminal_costs: list
    control_sizes: list[int]
    horizon: int
    name: str = "problem"
    _cache: dict = field(default_factory=dict, repr=False)

    @property
    def n(self) -> int:
        return self.x.numel()

    @property
    def m(self) -> int:
        return self.u.numel()

    @property
    def n_p(self) -> int:
        return self.p.numel()

    @property
    def n_costs(self) -> int:
        return len(self.stage_costs)

    # -- compiled maps -----------------------------------------------------------------------------
    @cached_property
    def dynamics(self) -> ca.Function:
        return ca.Function(f"{self.name}_f", [self.x, self.u, self.p], [self.x_next])

    @cached_property
    def stage(self) -> ca.Function:
        return ca.Function(f"{self.name}_c", [self.x, self.u, self.p], [ca.vertcat(*self.stage_costs)])

    @cached_property
    def terminal(self) -> ca.Function:
        return ca.Function(f"{self.name}_cT", [self.x], [ca.vertcat(*self.terminal_costs)])

    @cached_property
    def _lq_step(self) -> ca.Function:
        """(x, u, p) -> A, B, Q, l, R, r, S for all costs (players stacked horizontally)."""
        x, u, n = self.x, self.u, self.n
        xu = ca.vertcat(x, u)
        A, B = ca.jacobian(self.x_next, x), ca.jacobian(self.x_next, u)
        Q, l, R, r, S = [], [], [], [], []
        for c in self.stage_costs:
            H, g = ca.hessian(c, xu)
            Q.append(H[:n, :n]), l.append(g[:n]), R.append(H[n:, n:]), r.append(g[n:])
            S.append(H[n:, :n])
        return ca.Function(f"{self.name}_lq", [x, u, self.p],
                           [A, B, _stack(Q), _stack(l), _stack(R), _stack(r), _stack(S)])

    @cached_property
    def _lq_terminal(self) -> ca.Function:
        Q, l = [], []
        for c in self.terminal_costs:
            H, g = ca.hessian(c, self.x)
            Q.append(H), l.append(g)
        return ca.Function(f"{self.name}_lqT", [self.x], [_stack(Q), _stack(l)])

    @cached_property
    def _rollout(self) -> ca.Function:
        """mapaccum over T of: u = u_ref − P (x − x_ref) − α;  x⁺ = f(x, u, p)."""
        n, m = self.n, self.m
        x, u_ref, x_ref = ca.SX.sym("x", n), ca.SX.sym("u_ref", m), ca.SX.sym("x_ref", n)
        P, alpha, p = ca.SX.sym("P", m, n), ca.SX.sym("alpha", m), ca.SX.sym("p", self.n_p)
        u = u_ref - P @ (x - x_ref) - alpha
        step = ca.Function("step", [x, u_ref, x_ref, P, alpha, p],
                           [self.dynamics(x, u, p), u])
        return step.mapaccum(f"{self.name}_rollout", self.horizon)

    @cached_property
    def _costs_map(self) -> ca.Function:
        return self.stage.map(self.horizon)

    # -- numeric evaluation over the horizon (numpy in, numpy out) ---------------------------------
    def lq_approximation(self, X: np.ndarray, U: np.ndarray, Pm: np.ndarray) -> dict:
        """Jacobians/Hessians along (X (T+1, n), U (T, m)) with parameters Pm (T, n_p).

        Returns arrays A (T,n,n), B (T,n,m), Q (T+1,N,n,n), l (T+1,N,n), R (T,N,m,m),
        r (T,N,m), S (T,N,m,n); index T of Q and l is the terminal cost.
        """
        T, n, m, N = self.horizon, self.n, self.m, self.n_costs
        out = self._lq_step.map(T)(X[:T].T, U.T, Pm.T)
        A, B, Q, l, R, r, S = (np.asarray(o) for o in out)
        QT, lT = (np.asarray(o) for o in self._lq_terminal(X[T]))
        Q = np.concatenate([Q.reshape(n, T, N, n).transpose(1, 2, 0, 3),
                            QT.reshape(n, 1, N, n).transpose(1, 2, 0, 3)])
        l = np.concatenate([l.reshape(n, T, N).transpose(1, 2, 0), lT.reshape(n, 1, N).transpose(1, 2, 0)])
        return dict(A=A.reshape(n, T, n).transpose(1, 0, 2), B=B.reshape(n, T, m).transpose(1, 0, 2),
                    Q=Q, l=l, R=R.reshape(m, T, N, m).transpose(1, 2, 0, 3),
                    r=r.reshape(m, T, N).transpose(1, 2, 0), S=S.reshape(m, T, N, n).transpose(1, 2, 0, 3))

    def rollout(self, x0, U_ref, X_ref, P, alpha, Pm):
        """States (T+1, n) and controls (T, m) under u_t = u_ref_t − P_t (x_t − x_ref_t) − α_t."""
        T, n, m = self.horizon, self.n, self.m
        Xs, Us = self._rollout(x0, U_ref.T, X_ref[:T].T, P.transpose(1, 0, 2).reshape(m, T * n),
                               alpha.T, Pm.T)
        return np.vstack([np.asarray(x0, float).reshape(1, n), np.asarray(Xs).T]), np.asarray(Us).T

    def costs(self, X: np.ndarray, U: np.ndarray, Pm: np.ndarray) -> np.ndarray:
        """Each cost's total Σ_t cᵢ(x_t, u_t, p_t) + φᵢ(x_T), shape (N,)."""
        stage = np.asarray(self._costs_map(X[:-1].T, U.T, Pm.T)).sum(axis=1)
        return stage + np.asarray(self.terminal(X[-1])).ravel()

    def zero_parameters(self) -> np.ndarray:
        return np.zeros((self.horizon, self.n_p))
