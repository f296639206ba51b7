"""Reference twins shared by several test files: independent implementations (plain numpy,
scipy) that the toolbox's solvers are checked against, and the small games they are run on.

* :func:`best_response` — a player's optimal affine law against the others' fixed feedback laws
  (dynamic programming over (x, 1)): the FNE test of the Riccati recursion and of iLQGames;
* :func:`dense_qp` — an LQ demonstration problem condensed and solved as one dense QP (bounded:
  scipy's bounded least squares): the NLP's and the verification's reference optimum;
* :func:`lunar` — the lunar lander's belief system, game data and z₀ (optionally a box bound on
  player 1's thrust), on which :func:`dense_qp` is used;
* :func:`toy_game` — a two-player game with linear dynamics whose costs are quartic and/or
  coupled on demand (where the θ-gains of the LQ step are and are not exact);
* :class:`LanderReference` — the LQ lunar lander's intent demonstration as an independent numpy
  model (its own Riccati recursion and dense QP, from the maths and the scenario's numbers only).
"""

from dataclasses import dataclass

import numpy as np
from scipy.optimize import lsq_linear

from intentdemo import GaussianBelief, ScenarioBuilder
from intentdemo.games.belief_system import BeliefSystem
from intentdemo.games.equilibrium import solve_game
from intentdemo.model.scenario import load_scenario


def best_response(lq, sizes, P, alpha, i):
    """Player i's optimal affine law against u_j = −P_j x − α_j (j ≠ i), by dynamic programming
    over the homogeneous state (x, 1)."""
    A, B, Q, l, R, r, S = (lq[k] for k in "A B Q l R r S".split())
    T, n, m = B.shape
    off = np.cumsum([0] + list(sizes))
    own = slice(off[i], off[i + 1])
    others = np.ones(m, bool)
    others[own] = False
    # cost-to-go V(x) = ½ [x;1]ᵀ W [x;1]
    W = np.zeros((n + 1, n + 1))
    W[:n, :n], W[:n, n], W[n, :n] = Q[T, i], l[T, i], l[T, i]
    gains, ffs = [], []
    for t in reversed(range(T)):
        # u = E [x; 1] + G v, with v player i's own control and the others' laws substituted
        E = np.zeros((m, n + 1))
        E[others, :n], E[others, n] = -P[t][others], -alpha[t][others]
        G = np.zeros((m, sizes[i]))
        G[own] = np.eye(sizes[i])
        # next homogeneous state: [x⁺; 1] = M [x; 1] + N v
        M = np.zeros((n + 1, n + 1))
        M[:n, :n], M[n, n] = A[t], 1.0
        M[:n] += B[t] @ E
        Nv = np.vstack([B[t] @ G, np.zeros((1, sizes[i]))])
        # stage cost ½ xᵀQx + lᵀx + ½uᵀRu + rᵀu + uᵀSx as ½ [y;v]ᵀ H [y;v] with y = [x; 1]
        Cyy = np.zeros((n + 1, n + 1))
        Cyy[:n, :n], Cyy[:n, n], Cyy[n, :n] = Q[t, i], l[t, i], l[t, i]
        Sy = np.hstack([S[t, i], r[t, i][:, None]])           # u-y cross terms, with rᵀu
        Hyy = Cyy + E.T @ R[t, i] @ E + E.T @ Sy + Sy.T @ E + M.T @ W @ M
        Hvy = G.T @ R[t, i] @ E + G.T @ Sy + Nv.T @ W @ M
        Hvv = G.T @ R[t, i] @ G + Nv.T @ W @ Nv
        K = np.linalg.solve(Hvv, Hvy)                          # v = −K [x; 1]
        gains.append(K[:, :n]), ffs.append(K[:, n])
        W = Hyy - Hvy.T @ K
        W = 0.5 * (W + W.T)
    return np.array(gains[::-1]), np.array(ffs[::-1])


def lunar(bound=None, rho2=4.0):
    sc = load_scenario("lunar_lander")
    if bound is not None:   # box bound on the human's thrust (player 1)
        sc.control_bounds["human"] = type("B", (), {"lower": np.array([-bound]),
                                                     "upper": np.array([bound])})()
    game = solve_game(sc)
    system = BeliefSystem(sc, 1.0, rho2)
    return sc, system, game.policy.flat(), system.z0()


def dense_qp(problem, z0, params, bounds=None):
    """Independent solution of an LQ demonstration problem: condense the dynamics into
    δZ = G δU, form J(δU) = J₀ + gᵀδU + ½δUᵀHδU with numpy, and solve it exactly (bounded:
    by scipy's bounded least squares on the Cholesky factor of H)."""
    T, nz, m = problem.horizon, problem.n, problem.m
    X0, U0 = problem.rollout(z0, np.zeros((T, m)), np.zeros((T + 1, nz)), np.zeros((T, m, nz)),
                             np.zeros((T, m)), params)
    lq = problem.lq_approximation(X0, U0, params)
    G = np.zeros(((T + 1) * nz, T * m))
    for t in range(T):
        G[(t + 1) * nz:(t + 2) * nz] = lq["A"][t] @ G[t * nz:(t + 1) * nz]
        G[(t + 1) * nz:(t + 2) * nz, t * m:(t + 1) * m] += lq["B"][t]
    Qz = np.zeros(((T + 1) * nz,) * 2)
    R = np.zeros((T * m,) * 2)
    S = np.zeros((T * m, (T + 1) * nz))
    for t in range(T + 1):
        Qz[t * nz:(t + 1) * nz, t * nz:(t + 1) * nz] = lq["Q"][t, 0]
    for t in range(T):
        R[t * m:(t + 1) * m, t * m:(t + 1) * m] = lq["R"][t, 0]
        S[t * m:(t + 1) * m, t * nz:(t + 1) * nz] = lq["S"][t, 0]
    H = G.T @ Qz @ G + R + S @ G + G.T @ S.T
    g = G.T @ lq["l"][:, 0].ravel() + lq["r"][:, 0].ravel()
    if bounds is None:
        dU = np.linalg.solve(H, -g)
    else:
        L = np.linalg.cholesky(H).T          # H = LᵀL:  J = ½‖L δU + L⁻ᵀg‖² + const
        dU = lsq_linear(L, -np.linalg.solve(L.T, g), bounds=bounds, method="bvls", tol=1e-14).x
    U = U0 + dU.reshape(T, m)
    X = X0 + (G @ dU).reshape(T + 1, nz)
    return X, U, float(problem.costs(X, U, params)[0])


def toy_game(quartic: float, coupled: float):
    """Linear dynamics; costs quartic in the states when ``quartic`` > 0; player 1's problem
    depends on player 2 only when ``coupled`` > 0."""
    sc = ScenarioBuilder("toy", dt=0.1, horizon=20)
    p1, p2 = sc.state("p1 p2")
    goal, = sc.intent("goal")
    u1, = sc.player("one", "u")
    u2, = sc.player("two", "u", estimator=GaussianBelief([0.0], 1.0))
    sc.discrete_dynamics([p1 + 0.1 * u1 + 0.05 * coupled * u2, p2 + 0.1 * u2])
    sc.cost("one", stage=(p1 - goal) ** 2 + quartic * (p1 - goal) ** 4 + u1 ** 2
            + coupled * (p2 - p1) ** 2)
    sc.cost("two", stage=(p2 - p1) ** 2 + quartic * (p2 - goal) ** 4 + u2 ** 2)
    return sc.build(x0=[2.0, -1.0], theta=[1.0])


@dataclass
class LanderReference:
    """An independent numpy model of the LQ lunar lander's intent demonstration (paper Sec. IV-A).

    Written from the maths and the scenario's numbers only (nothing from intentdemo's game, belief
    system or solvers), so the package can be checked against it:

    * the physical map of a planar double integrator under gravity, exact for controls held over ΔT;
    * the complete-information feedback Nash equilibrium by the coupled Riccati recursion
      (Başar & Olsder, Cor. 6.1) over the homogeneous state x̂ = (x, θ, 1): uⁱ_t = −P̂ⁱ_t x̂;
    * the demonstration problem (paper eq. (1)) over ẑ = (x, θ̂, θ*, 1) with the autopilot's
      gradient-MLE update θ̂⁺ = θ̂ + 2α K_θᵀ (u¹ − π¹(x; θ̂)), K_θ = ∂π¹/∂θ, solved as ONE dense QP
      in player 1's controls (U ↦ ½UᵀHU + gᵀU + const), from any time t₀ and state ẑ.

    Costs are the scenario's (no factor ½): human c¹ = w_g(px − θ)² + w_e a_h²,
    c¹_T = w_T((px − θ)² + vx²); autopilot c² = w_g²(px − θ)² + w_a py² + w_d vy² + w_e²‖a‖²,
    c²_T = w_T²((px − θ)² + vx² + py² + vy²); the demonstration objective
    Σ_{t=0}^{T−1} ρ1 c¹_t + ρ1 c¹_T + ρ2 Σ_{t=0}^{T} (θ̂_t − θ*)².
    """

    p: dict            # the scenario's PARAMETERS (with overrides)
    rho1: float
    rho2: float

    # -- physics and costs over x̂ = (px, py, vx, vy, θ, 1) ----------------------------------------
    def __post_init__(self):
        p, dt = self.p, self.p["dt"]
        self.T, self.alpha = int(p["horizon"]), float(p["mle_step"])
        A = np.eye(6)
        A[0, 2] = A[1, 3] = dt
        A[1, 5], A[3, 5] = -0.5 * p["gravity"] * dt ** 2, -p["gravity"] * dt
        acc = np.zeros((6, 2))                      # (ax, ay) total accelerations
        acc[0, 0] = acc[1, 1] = 0.5 * dt ** 2
        acc[2, 0] = acc[3, 1] = dt
        self.A, self.B = A, [acc[:, :1], acc]       # human: ax only; autopilot: (ax, ay)
        e_goal = np.array([1.0, 0, 0, 0, -1.0, 0])  # px − θ
        unit = np.eye(6)
        outer = lambda v: np.outer(v, v)            # noqa: E731
        self.Q = [p["human_goal_weight"] * outer(e_goal),
                  p["pilot_goal_weight"] * outer(e_goal) + p["pilot_altitude_weight"] * outer(unit[1])
                  + p["pilot_descent_weight"] * outer(unit[3])]
        self.QT = [p["human_terminal_weight"] * (outer(e_goal) + outer(unit[2])),
                   p["pilot_terminal_weight"] * (outer(e_goal) + outer(unit[2]) + outer(unit[1])
                                                 + outer(unit[3]))]
        self.R = [p["human_effort_weight"] * np.eye(1), p["pilot_effort_weight"] * np.eye(2)]
        self.P = self._feedback_nash()              # [(T, 1, 6), (T, 2, 6)]

    def _feedback_nash(self):
        """Coupled Riccati: (Rᵢ + BᵢᵀZᵢBᵢ)Pᵢ + BᵢᵀZᵢ Σ_{j≠i} BⱼPⱼ = BᵢᵀZᵢA, Zᵢ ← Qᵢ + PᵢᵀRᵢPᵢ + FᵀZᵢF."""
        A, B, sizes = self.A, self.B, [1, 2]
        off = np.cumsum([0] + sizes)
        Z = [q.copy() for q in self.QT]
        gains = [np.zeros((self.T, m, 6)) for m in sizes]
        for t in reversed(range(self.T)):
            M, rhs = np.zeros((3, 3)), np.zeros((3, 6))
            for i in range(2):
                rows = slice(off[i], off[i + 1])
                rhs[rows] = B[i].T @ Z[i] @ A
                for j in range(2):
                    M[rows, off[j]:off[j + 1]] = B[i].T @ Z[i] @ B[j] + (self.R[i] if i == j else 0)
            Pt = np.linalg.solve(M, rhs)
            F = A - sum(B[j] @ Pt[off[j]:off[j + 1]] for j in range(2))
            for i in range(2):
                Pi = Pt[off[i]:off[i + 1]]
                gains[i][t] = Pi
                Z[i] = self.Q[i] + Pi.T @ self.R[i] @ Pi + F.T @ Z[i] @ F
        return gains

    def law(self, i: int, t: int, x, theta) -> np.ndarray:
        """Player i's FNE law πⁱ_t(x; θ)."""
        return -self.P[i][t] @ np.concatenate([x, np.atleast_1d(theta), [1.0]])

    def theta_gain(self, t: int) -> np.ndarray:
        """K_θ,t = ∂π¹_t/∂θ (1 × 1)."""
        return -self.P[0][t][:, 4:5]

    # -- the demonstration problem over ẑ = (px, py, vx, vy, θ̂, θ*, 1) -----------------------------
    def step_matrices(self, t: int):
        """ẑ⁺ = 𝒜_t ẑ + ℬ_t u¹ with u² = π²_t(x; θ̂) and the gradient-MLE update of θ̂."""
        P1, P2 = self.P[0][t], self.P[1][t]
        hat = np.zeros((6, 7))                    # x̂ as a function of ẑ with θ = θ̂
        hat[:4, :4] = np.eye(4)
        hat[4, 4], hat[5, 6] = 1.0, 1.0
        Az = np.zeros((7, 7))
        Bz = np.zeros((7, 1))
        phys = self.A - self.B[1] @ P2            # autopilot's law substituted (it acts on θ̂)
        Az[[0, 1, 2, 3, 6]] = (phys @ hat)[[0, 1, 2, 3, 5]]
        Bz[:4] = self.B[0][:4]
        K = self.theta_gain(t)                    # θ̂⁺ = θ̂ + 2αKᵀ(u¹ − π¹(x; θ̂)), π¹ = −P1 x̂
        Az[4] = hat[4] + 2 * self.alpha * (K.T @ (P1 @ hat))[0]
        Bz[4] = 2 * self.alpha * K[0, 0]
        Az[5, 5] = 1.0
        return Az, Bz

    def state_costs(self, t: int, terminal: bool) -> np.ndarray:
        """C_t with c̄(ẑ) = ẑᵀ C_t ẑ (player 1's task state cost at θ* and ρ2 (θ̂ − θ*)²)."""
        emb = np.zeros((6, 7))                    # x̂ with θ = θ* (player 1's own cost)
        emb[:4, :4] = np.eye(4)
        emb[4, 5], emb[5, 6] = 1.0, 1.0
        Q = self.QT[0] if terminal else self.Q[0]
        demo = np.zeros(7)
        demo[4], demo[5] = 1.0, -1.0
        return self.rho1 * emb.T @ Q @ emb + self.rho2 * np.outer(demo, demo)

    def z0(self, x0=None, theta_hat0=None, theta=None) -> np.ndarray:
        p = self.p
        return np.concatenate([p["x0"] if x0 is None else x0,
                               p["theta_hat0"] if theta_hat0 is None else np.atleast_1d(theta_hat0),
                               p["theta"] if theta is None else np.atleast_1d(theta), [1.0]])

    def dense_qp(self, z0: np.ndarray, t0: int = 0):
        """The demonstration problem from (t₀, ẑ₀) as one QP: J(U) = ½UᵀHU + gᵀU + k over
        U = (u¹_{t₀}, …, u¹_{T−1}). Returns (H, g, k, Φ, Γ) with ẑ_t = Φ_t ẑ₀ + Γ_t U."""
        n = self.T - t0
        Phi = [np.eye(7)]
        Gam = [np.zeros((7, n))]
        for k, t in enumerate(range(t0, self.T)):
            Az, Bz = self.step_matrices(t)
            Phi.append(Az @ Phi[-1])
            G = Az @ Gam[-1]
            G[:, k] += Bz[:, 0]
            Gam.append(G)
        H = 2 * self.rho1 * self.p["human_effort_weight"] * np.eye(n)
        g, k0 = np.zeros(n), 0.0
        for k in range(n + 1):
            C = self.state_costs(t0 + k, terminal=k == n)
            a = Phi[k] @ z0
            H += 2 * Gam[k].T @ C @ Gam[k]
            g += 2 * Gam[k].T @ C @ a
            k0 += a @ C @ a
        return H, g, k0, Phi, Gam

    def optimum(self, z0: np.ndarray, t0: int = 0):
        """(U*, J*) of the demonstration problem from (t₀, ẑ₀)."""
        H, g, k0, _, _ = self.dense_qp(z0, t0)
        U = np.linalg.solve(H, -g)
        return U, float(0.5 * U @ H @ U + g @ U + k0)

    def objective(self, z0: np.ndarray, U: np.ndarray, t0: int = 0) -> float:
        H, g, k0, _, _ = self.dense_qp(z0, t0)
        return float(0.5 * U @ H @ U + g @ U + k0)
