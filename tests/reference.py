"""Reference twins shared by several test files: independent implementations (plain numpy,
scipy) that the toolbox's solvers are checked against, and the small games they are run on.

* :func:`best_response` — a player's optimal affine law against the others' fixed feedback laws
  (dynamic programming over (x, 1)): the FNE test of the Riccati recursion and of iLQGames;
* :func:`dense_qp` — an LQ demonstration problem condensed and solved as one dense QP (bounded:
  scipy's bounded least squares): the NLP's and the verification's reference optimum;
* :func:`lunar` — the lunar lander's belief system, game data and z₀ (optionally a box bound on
  player 1's thrust), on which :func:`dense_qp` is used;
* :func:`toy_game` — a two-player game with linear dynamics whose costs are quartic and/or
  coupled on demand (where the θ-gains of the LQ step are and are not exact).

(tests/lq_reference.py is the lunar lander's independent numpy model, used by
test_lunar_lander.py.)
"""

import numpy as np
from scipy.optimize import lsq_linear

from intentdemo import GaussianBelief, ScenarioBuilder
from intentdemo.belief_system import BeliefSystem
from intentdemo.game import solve_game
from intentdemo.scenario import load_scenario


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
