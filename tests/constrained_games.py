"""Games with hard constraints for tests/test_constrained_games.py, built at the ILQProblem level
(none of them is a shipped scenario; the three-player intersection is the shipped scenario's,
through intentdemo.benchmarks.constrained_intersection), an independent numpy reference for the LQ
one, and Ipopt best responses and optima."""

import casadi as ca
import numpy as np

from intentdemo.benchmarks.baseline import lq_feedback_nash_numpy
from intentdemo.solvers.constraints import Constraint
from intentdemo.solvers.problem import ILQProblem

DT = 0.1
STARTS = [(-2.0, 0.0), (2.0, 0.1), (0.1, -2.0)]
GOALS = [(2.0, 0.0), (-2.0, 0.1), (0.1, 2.0)]
W_GOAL, W_U = 1.0, 0.1          # stage DT·(0.1·W_GOAL‖p − goal‖² + W_U‖a‖²), terminal W_GOAL‖p − goal‖² + ‖v‖²


def _point_mass_model(n_players, constants):
    """Planar double integrators x_i = (px, py, vx, vy), u_i = (ax, ay) (exact discretisation),
    each player's cost its distance to its goal and its effort (weights κ = (W_GOAL, W_U) as
    constants if ``constants``)."""
    x, u = ca.SX.sym("x", 4 * n_players), ca.SX.sym("u", 2 * n_players)
    kappa = ca.SX.sym("kappa", 2) if constants else ca.SX(0, 1)
    w_goal, w_u = (kappa[0], kappa[1]) if constants else (W_GOAL, W_U)
    pos = [x[4 * i:4 * i + 2] for i in range(n_players)]
    vel = [x[4 * i + 2:4 * i + 4] for i in range(n_players)]
    acc = [u[2 * i:2 * i + 2] for i in range(n_players)]
    x_next = ca.vertcat(*[ca.vertcat(pos[i] + DT * vel[i] + 0.5 * DT ** 2 * acc[i],
                                     vel[i] + DT * acc[i]) for i in range(n_players)])
    stage = [DT * (0.1 * w_goal * ca.sumsqr(pos[i] - ca.DM(GOALS[i])) + w_u * ca.sumsqr(acc[i]))
             for i in range(n_players)]
    terminal = [w_goal * ca.sumsqr(pos[i] - ca.DM(GOALS[i])) + ca.sumsqr(vel[i])
                for i in range(n_players)]
    x0 = np.concatenate([np.r_[s, 0.0, 0.0] for s in STARTS[:n_players]])
    values = np.array([W_GOAL, W_U]) if constants else np.zeros(0)
    return dict(x=x, u=u, p=ca.SX(0, 1), x_next=x_next, stage_costs=stage, terminal_costs=terminal,
                control_sizes=[2] * n_players, constants=kappa, constant_values=values), \
        (pos, vel, acc), x0


def point_masses(n_players=2, horizon=30, min_distance=0.5, u_max=None, constants=False,
                 jit=False, name="point_masses"):
    """Point masses crossing each other's path towards their goals; constraints: a shared
    minimum distance between every pair (stage and terminal) and, with ``u_max``, private
    actuator limits |a_i| ≤ u_max componentwise."""
    model, (pos, _, acc), x0 = _point_mass_model(n_players, constants)
    constraints = [Constraint(f"distance {i + 1}-{j + 1}",
                              min_distance ** 2 - ca.sumsqr(pos[i] - pos[j]), when="both")
                   for i in range(n_players) for j in range(i + 1, n_players)]
    if u_max is not None:
        constraints += [Constraint(f"actuator {i + 1}", ca.vertcat(acc[i] - u_max, -acc[i] - u_max),
                                   players=(i,)) for i in range(n_players)]
    return ILQProblem(**model, horizon=horizon, name=name, jit=jit,
                      constraints=tuple(constraints)), x0


HEADING = 0.1                   # player 1's private stage equality a1x − a1y = HEADING


def rendezvous(horizon=20, jit=False):
    """The LQ game of two point masses with linear equalities: shared at the end, p1_T = p2_T
    ('rendezvous'); private to player 1 at every step, a1x − a1y = HEADING ('heading')."""
    model, (pos, _, acc), x0 = _point_mass_model(2, False)
    constraints = (Constraint("rendezvous", pos[0] - pos[1], when="terminal", equality=True),
                   Constraint("heading", acc[0][0] - acc[0][1] - HEADING, players=(0,),
                              equality=True))
    return ILQProblem(**model, horizon=horizon, name="rendezvous", jit=jit,
                      constraints=constraints), x0


# -- the LQ rendezvous game in numpy, from the maths above only ------------------------------------
def _matrices():
    I2, Z2 = np.eye(2), np.zeros((2, 2))
    Ab = np.block([[I2, DT * I2], [Z2, I2]])
    Bb = np.vstack([0.5 * DT ** 2 * I2, DT * I2])
    A, B = np.zeros((8, 8)), np.zeros((8, 4))
    A[:4, :4] = A[4:, 4:] = Ab
    B[:4, :2] = B[4:, 2:] = Bb
    C = np.zeros((2, 8))                                    # p1 − p2
    C[:, 0:2], C[:, 4:6] = I2, -I2
    a = np.array([1.0, -1.0, 0.0, 0.0])                     # ∇_u of the heading equality
    return A, B, C, a


def rendezvous_gains(T, penalties):
    """The feedback-Nash gains of the augmented LQ game (the AL penalties' curvature μ∇gᵀ∇g
    added to the players subject to each equality), by the numpy coupled Riccati recursion."""
    A, B, C, a = _matrices()
    Q = np.zeros((T + 1, 2, 8, 8))
    R = np.zeros((T, 2, 4, 4))
    for i in range(2):
        o = 4 * i
        Q[:T, i, o:o + 2, o:o + 2] = 2 * DT * 0.1 * W_GOAL * np.eye(2)
        Q[T, i, o:o + 2, o:o + 2] = 2 * W_GOAL * np.eye(2)
        Q[T, i, o + 2:o + 4, o + 2:o + 4] = 2 * np.eye(2)
        Q[T, i] += penalties["rendezvous"][i] * C.T @ C
        R[:, i, 2 * i:2 * i + 2, 2 * i:2 * i + 2] = 2 * DT * W_U * np.eye(2)
    R[:, 0] += penalties["heading"][0] * np.outer(a, a)
    lq = dict(A=np.tile(A, (T, 1, 1)), B=np.tile(B, (T, 1, 1)), Q=Q, l=np.zeros((T + 1, 2, 8)),
              R=R, r=np.zeros((T, 2, 4)), S=np.zeros((T, 2, 4, 8)))
    return lq_feedback_nash_numpy(lq, [2, 2])[0]


def rendezvous_equilibrium(x0, P):
    """The nominal Ū and multipliers (λ_heading (T,), λ_rendezvous (2,), equal for both
    players: the variational equilibrium) at which every player's Lagrangian is stationary in
    its own controls, the other playing u = ū − P(x − x̄), and both equalities hold: the
    stacked KKT conditions, affine in (Ū, λ), solved as one linear system."""
    A, B, C, a = _matrices()
    T = P.shape[0]
    goals = [np.array(g) for g in GOALS[:2]]

    def residual(z):
        U, lam_h, lam_r = z[:4 * T].reshape(T, 4), z[4 * T:5 * T], z[5 * T:]
        X = [x0]
        for t in range(T):
            X.append(A @ X[-1] + B @ U[t])
        X = np.array(X)
        out = []
        for i in range(2):
            o, own = 4 * i, slice(2 * i, 2 * i + 2)
            others = np.ones(4, bool)
            others[own] = False
            p = np.zeros(8)                                   # ∇ of player i's terminal Lagrangian
            p[o:o + 2] = 2 * W_GOAL * (X[T, o:o + 2] - goals[i])
            p[o + 2:o + 4] = 2 * X[T, o + 2:o + 4]
            p += C.T @ lam_r
            grad = np.empty((T, 2))
            for t in reversed(range(T)):
                lx, lu = np.zeros(8), np.zeros(4)
                lx[o:o + 2] = 2 * DT * 0.1 * W_GOAL * (X[t, o:o + 2] - goals[i])
                lu[own] = 2 * DT * W_U * U[t, own]
                if i == 0:
                    lu += lam_h[t] * a
                grad[t] = lu[own] + B[:, own].T @ p
                Po = P[t][others]
                p = lx + A.T @ p - Po.T @ (lu[others] + B[:, others].T @ p)
            out.append(grad.ravel())
        out.append(U[:, 0] - U[:, 1] - HEADING)
        out.append(C @ X[T])
        return np.concatenate(out)

    size = 5 * T + 2
    b = residual(np.zeros(size))
    M = np.column_stack([residual(e) - b for e in np.eye(size)])
    z = np.linalg.solve(M, -b)
    return z[:4 * T].reshape(T, 4), z[4 * T:5 * T], z[5 * T:]


# -- independent optima by Ipopt -------------------------------------------------------------------
def _ipopt(opti, cost):
    opti.minimize(cost)
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "tol": 1e-10,
                                                 "constr_viol_tol": 1e-10, "max_iter": 3000})
    sol = opti.solve()
    return sol


def _constrain(opti, c, value):
    opti.subject_to(value == 0 if c.equality else value <= 0)


def ipopt_best_response(game, policy, x0, player):
    """Player ``player``'s cost at its best response against the others' laws
    u = ū − P(x − x̄) by Ipopt (multiple shooting, every constraint it is subject to, started at
    the equilibrium), from the game's expressions only."""
    T, n = game.horizon, game.n
    off = np.cumsum([0] + list(game.control_sizes))
    kappa = ca.DM(game.constant_values)
    step = ca.Function("step", [game.x, game.u, game.constants],
                       [game.x_next, game.stage_costs[player]])
    end = ca.Function("end", [game.x, game.constants], [game.terminal_costs[player]])
    mine = [c for c in game.constraints if player in c.subject(game.n_costs)]
    g = [ca.Function("g", [game.x, game.u, game.constants], [c.g]) for c in mine]
    opti = ca.Opti()
    X, V = opti.variable(n, T + 1), opti.variable(off[player + 1] - off[player], T)
    X_eq, U_eq = game.rollout(x0, policy.u_ref, policy.x_ref, policy.P,
                              np.zeros_like(policy.u_ref), game.zero_parameters())
    opti.set_initial(X, X_eq.T)
    opti.set_initial(V, U_eq[:, off[player]:off[player + 1]].T)
    opti.subject_to(X[:, 0] == x0)
    cost = 0
    for t in range(T):
        law = ca.DM(policy.u_ref[t]) - ca.DM(policy.P[t]) @ (X[:, t] - ca.DM(policy.x_ref[t]))
        u = ca.vertcat(law[:off[player]], V[:, t], law[off[player + 1]:])
        x_next, c = step(X[:, t], u, kappa)
        opti.subject_to(X[:, t + 1] == x_next)
        cost += c
        for con, gf in zip(mine, g):
            if con.stage:
                _constrain(opti, con, gf(X[:, t], u, kappa))
    for con, gf in zip(mine, g):
        if con.terminal:
            _constrain(opti, con, gf(X[:, T], ca.DM.zeros(game.m), kappa))
    return float(_ipopt(opti, cost + end(X[:, T], kappa)).value(cost + end(X[:, T], kappa)))


def obstacle(horizon=40, jit=False):
    """One point mass from (−2, 0.1) to (2, 0) around a disc of radius 0.6 at the origin
    (stage and terminal), stopping at the end (terminal equality v_T = 0)."""
    x, u = ca.SX.sym("x", 4), ca.SX.sym("u", 2)
    pos, vel = x[0:2], x[2:4]
    x_next = ca.vertcat(pos + DT * vel + 0.5 * DT ** 2 * u, vel + DT * u)
    goal = ca.DM([2.0, 0.0])
    constraints = (Constraint("obstacle", 0.36 - ca.sumsqr(pos), when="both"),
                   Constraint("stop", vel, when="terminal", equality=True))
    problem = ILQProblem(x, u, ca.SX(0, 1), x_next, [DT * (0.1 * ca.sumsqr(pos - goal)
                                                            + 0.1 * ca.sumsqr(u))],
                         [ca.sumsqr(pos - goal)], [2], horizon, name="obstacle", jit=jit,
                         constraints=constraints)
    return problem, np.array([-2.0, 0.1, 0.0, 0.0])


def ipopt_optimum(problem, x0, lower, upper):
    """The one-player problem's constrained optimum (with lower ≤ u ≤ upper) by Ipopt."""
    T = problem.horizon
    step = ca.Function("step", [problem.x, problem.u], [problem.x_next, problem.stage_costs[0]])
    end = ca.Function("end", [problem.x], [problem.terminal_costs[0]])
    opti = ca.Opti()
    X, U = opti.variable(problem.n, T + 1), opti.variable(problem.m, T)
    opti.subject_to(X[:, 0] == x0)
    opti.set_initial(X, np.linspace(x0, np.r_[2.0, 0.0, 0.0, 0.0], T + 1).T + np.r_[0, 1, 0, 0][:, None])
    cost = 0
    for t in range(T):
        x_next, c = step(X[:, t], U[:, t])
        opti.subject_to(X[:, t + 1] == x_next)
        opti.subject_to(opti.bounded(lower, U[:, t], upper))
        cost += c
    for c in problem.constraints:
        gf = ca.Function("g", [problem.x], [c.g])
        for t in (range(T + 1) if c.when == "both" else [T] if c.terminal else range(T)):
            _constrain(opti, c, gf(X[:, t]))
    cost += end(X[:, T])
    return float(_ipopt(opti, cost).value(cost))
