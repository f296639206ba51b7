"""Plain-numpy reference implementations, the baselines of the suite (and independent checks).

* :func:`lq_feedback_nash_numpy` — the coupled feedback-Nash Riccati recursion of
  :mod:`intentdemo.solvers.lq.riccati`, written as a Python loop over t with numpy matrices.
* :class:`UnicycleGameNumpy` — the three-player unicycle benchmark game exactly as its spec
  describes the reference C++ solver: RK4 (2 sub-steps) rollouts, the forward-Euler Jacobians
  A = I + ΔT ∂f/∂x, B = ΔT ∂f/∂u, hand-written cost gradients and Hessians, +5I regularisation,
  α ← 0.75α then halving until the rollout stays within the L∞ trust region, and convergence
  when the accepted step moved no state by 0.1 or more. Nothing of CasADi is used.
* :class:`DMStepCalls` — the closed loop's per-step Functions called on numpy arguments through
  DM conversion, as the simulator did before :class:`intentdemo.experiment.simulate.StepCalls`.
"""

from __future__ import annotations

import numpy as np


def regularize(lq: dict, sizes: list[int], state_reg: float, control_reg: float) -> dict:
    """A copy of ``lq`` with εₓI added to every Q (t = 0..T) and εᵤI to each player's own R block."""
    lq = dict(lq, Q=lq["Q"] + state_reg * np.eye(lq["Q"].shape[-1]), R=lq["R"].copy())
    starts = np.cumsum([0, *sizes])
    for i in range(len(sizes)):
        own = slice(starts[i], starts[i + 1])
        lq["R"][:, i, own, own] += control_reg * np.eye(sizes[i])
    return lq


def lq_feedback_nash_numpy(lq: dict, sizes: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """(P (T, m, n), α (T, m)) of the LQ game in the layout of ``ILQProblem.lq_approximation``."""
    A, B, Q, l, R, r, S = (lq[k] for k in ("A", "B", "Q", "l", "R", "r", "S"))
    T, n, m = B.shape
    N = len(sizes)
    starts = np.cumsum([0, *sizes])
    Z, zeta = Q[T].copy(), l[T].copy()
    P, alpha = np.empty((T, m, n)), np.empty((T, m))
    H, Y = np.empty((m, m)), np.empty((m, n + 1))
    for t in reversed(range(T)):
        At, Bt = A[t], B[t]
        for i in range(N):
            rows = slice(starts[i], starts[i + 1])
            BZ = Bt[:, rows].T @ Z[i]
            H[rows] = R[t, i, rows] + BZ @ Bt
            Y[rows, :n] = S[t, i, rows] + BZ @ At
            Y[rows, n] = r[t, i, rows] + Bt[:, rows].T @ zeta[i]
        sol = np.linalg.solve(H, Y)
        Pt, at = sol[:, :n], sol[:, n]
        F, beta = At - Bt @ Pt, -Bt @ at
        for i in range(N):
            Ri, Si = R[t, i], S[t, i]
            zeta[i] = l[t, i] + Pt.T @ (Ri @ at - r[t, i]) - Si.T @ at + F.T @ (zeta[i] + Z[i] @ beta)
            Z[i] = Q[t, i] + Pt.T @ Ri @ Pt - Si.T @ Pt - Pt.T @ Si + F.T @ Z[i] @ F
        P[t], alpha[t] = Pt, at
    return P, alpha


class UnicycleGameNumpy:
    """The benchmark game in numpy (parameters: ``scenarios.unicycle_benchmark.PARAMETERS``)."""

    def __init__(self, p: dict):
        self.p = p
        self.dt, self.T = float(p["dt"]), int(p["horizon"])
        self.h = self.dt / p["substeps"]
        self.goals = np.asarray(p["goals"], float)

    # -- dynamics ---------------------------------------------------------------------------------
    @staticmethod
    def rate(x: np.ndarray, u: np.ndarray) -> np.ndarray:
        X, Uc = x.reshape(3, 4), u.reshape(3, 2)
        th, v = X[:, 2], X[:, 3]
        return np.column_stack([v * np.cos(th), v * np.sin(th), Uc[:, 0], Uc[:, 1]]).ravel()

    def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        h = self.h
        for _ in range(self.p["substeps"]):
            k1 = h * self.rate(x, u)
            k2 = h * self.rate(x + k1 / 2, u)
            k3 = h * self.rate(x + k2 / 2, u)
            k4 = h * self.rate(x + k3, u)
            x = x + (k1 + 2 * (k2 + k3) + k4) / 6
        return x

    def euler_jacobians(self, X: np.ndarray):
        """A_t = I + ΔT ∂f/∂x, B_t = ΔT ∂f/∂u at the knots t < T."""
        T, dt = self.T, self.dt
        A = np.tile(np.eye(12), (T, 1, 1))
        B = np.zeros((T, 12, 6))
        for i in range(3):
            px, py, th, v = 4 * i, 4 * i + 1, 4 * i + 2, 4 * i + 3
            s, c, vv = np.sin(X[:T, th]), np.cos(X[:T, th]), X[:T, v]
            A[:, px, th] += -vv * s * dt
            A[:, px, v] += c * dt
            A[:, py, th] += vv * c * dt
            A[:, py, v] += s * dt
            B[:, th, 2 * i] = dt
            B[:, v, 2 * i + 1] = dt
        return A, B

    # -- costs ------------------------------------------------------------------------------------
    def _state_terms(self, X: np.ndarray, terminal: bool):
        """Value, gradient and Hessian in x of every player's state terms at the rows of X."""
        p = self.p
        K = X.shape[0]
        val, g, H = np.zeros((K, 3)), np.zeros((K, 3, 12)), np.zeros((K, 3, 12, 12))
        lo, hi = p["speed_bounds"]
        wv, wb, wp, r = p["speed_weight"], p["speed_bound_weight"], p["proximity_weight"], \
            p["proximity_radius"]
        for i in range(3):
            v = X[:, 4 * i + 3]
            iv = 4 * i + 3
            val[:, i] += 0.5 * wv * v ** 2
            g[:, i, iv] += wv * v
            H[:, i, iv, iv] += wv
            for gap, active in ((v - lo, v < lo), (v - hi, v > hi)):
                val[:, i] += np.where(active, 0.5 * wb * gap ** 2, 0)
                g[:, i, iv] += np.where(active, wb * gap, 0)
                H[:, i, iv, iv] += np.where(active, wb, 0)
            pi = slice(4 * i, 4 * i + 2)
            for j in range(3):
                if j == i:
                    continue
                pj = slice(4 * j, 4 * j + 2)
                D = X[:, pi] - X[:, pj]
                d = np.linalg.norm(D, axis=1)
                on = d < r
                ds = np.where(on, d, 1.0)
                val[:, i] += np.where(on, 0.5 * wp * (r - d) ** 2, 0)
                gD = np.where(on, -wp * (r - d) / ds, 0)[:, None] * D
                DD = D[:, :, None] * D[:, None, :]
                HD = wp * (DD / ds[:, None, None] ** 2 - (r - d)[:, None, None]
                           * (np.eye(2) / ds[:, None, None] - DD / ds[:, None, None] ** 3))
                HD *= on[:, None, None]
                g[:, i, pi] += gD
                g[:, i, pj] -= gD
                H[:, i, pi, pi] += HD
                H[:, i, pj, pj] += HD
                H[:, i, pi, pj] -= HD
                H[:, i, pj, pi] -= HD
            if terminal:
                e = X[:, pi] - self.goals[i]
                val[:, i] += 0.5 * p["goal_weight"] * np.sum(e ** 2, axis=1)
                g[:, i, pi] += p["goal_weight"] * e
                H[:, i, pi, pi] += p["goal_weight"] * np.eye(2)
        return val, g, H

    def quadratize(self, X: np.ndarray, U: np.ndarray, reg: tuple[float, float] = (0.0, 0.0)) -> dict:
        """Q (T+1, 3, 12, 12), l, R (T, 3, 6, 6), r, S = 0, with +reg₀I on Q, +reg₁I on own R."""
        T, wc = self.T, self.p["control_weight"]
        _, l_s, Q_s = self._state_terms(X[:T], terminal=False)
        _, l_T, Q_T = self._state_terms(X[T:], terminal=True)
        Q = np.concatenate([Q_s, Q_T]) + reg[0] * np.eye(12)
        R, r = np.zeros((T, 3, 6, 6)), np.zeros((T, 3, 6))
        for i in range(3):
            own = slice(2 * i, 2 * i + 2)
            R[:, i, own, own] = (wc + reg[1]) * np.eye(2)
            r[:, i, own] = wc * U[:, own]
        return dict(Q=Q, l=np.concatenate([l_s, l_T]), R=R, r=r, S=np.zeros((T, 3, 6, 12)))

    def costs(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        stage = self._state_terms(X[:self.T], terminal=False)[0].sum(axis=0)
        control = 0.5 * self.p["control_weight"] * (U ** 2).reshape(self.T, 3, 2).sum(axis=(0, 2))
        return stage + control + self._state_terms(X[self.T:], terminal=True)[0][0]

    # -- the benchmark's solver -------------------------------------------------------------------
    def rollout(self, x0, X_ref, U_ref, P, alpha, trust_region=np.inf):
        """u = ū − P(x − x̄) − α; ``None`` as soon as a state leaves the trust region."""
        T = self.T
        X, U = np.empty((T + 1, 12)), np.empty((T, 6))
        X[0] = x0
        for t in range(T + 1):
            dx = X[t] - X_ref[t]
            if np.max(np.abs(dx)) > trust_region:
                return None
            if t == T:
                break
            U[t] = U_ref[t] - P[t] @ dx - alpha[t]
            X[t + 1] = self.step(X[t], U[t])
        return X, U

    def solve(self, x0, *, tolerance=0.1, max_iterations=1000, initial_step=0.75,
              step_decrease=0.5, max_backtracking=100, trust_region=2.0, regularization=(5.0, 5.0)):
        """Cold start (zero-control rollout); returns X, U, costs, iterations, converged."""
        T = self.T
        U = np.zeros((T, 6))
        X, U = self.rollout(x0, np.zeros((T + 1, 12)), U, np.zeros((T, 6, 12)), np.zeros((T, 6)))
        for it in range(1, max_iterations + 1):
            A, B = self.euler_jacobians(X)
            P, alpha = lq_feedback_nash_numpy(dict(A=A, B=B, **self.quadratize(X, U, regularization)),
                                              [2, 2, 2])
            step = initial_step
            for _ in range(max_backtracking + 1):
                new = self.rollout(x0, X, U, P, step * alpha, trust_region)
                if new is not None:
                    break
                step *= step_decrease
            else:
                return X, U, self.costs(X, U), it, False
            change = np.max(np.abs(new[0] - X))
            X, U = new
            if change < tolerance:
                return X, U, self.costs(X, U), it, True
        return X, U, self.costs(X, U), max_iterations, False


class DMStepCalls:
    """:class:`intentdemo.experiment.simulate.StepCalls`'s interface, every call a plain CasADi
    call on numpy arguments (converted to and from DM)."""

    def __init__(self, system):
        self.system = system

    def estimates(self, z):
        return np.asarray(self.system.estimates(z)[0]).reshape(self.system.scenario.d, -1)

    def learner_actions(self, x, theta_hat, p):
        return [np.asarray(a).ravel() for a in self.system.learner_actions.call([x, theta_hat, p])]

    def observe(self, z, u, p):
        return np.asarray(self.system.observe(z, u, p)).ravel()
