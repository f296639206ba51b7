"""Games with hard constraints for tests/test_constrained_games.py, built at the ILQProblem level
(none of them is a shipped scenario)."""

import casadi as ca
import numpy as np

from intentdemo.solvers.constraints import Constraint
from intentdemo.solvers.problem import ILQProblem

DT = 0.1


def point_masses(n_players=2, horizon=30, min_distance=0.5, u_max=None, constants=False,
                 jit=False, name="point_masses"):
    """Planar double integrators x_i = (px, py, vx, vy), u_i = (ax, ay), crossing each other's
    path towards their goals; constraints: a shared minimum distance between every pair
    (stage and terminal) and, with ``u_max``, private actuator limits |u_i| ≤ u_max."""
    starts = [(-2.0, 0.0), (2.0, 0.1), (0.1, -2.0)][:n_players]
    goals = [(2.0, 0.0), (-2.0, 0.1), (0.1, 2.0)][:n_players]
    x, u = ca.SX.sym("x", 4 * n_players), ca.SX.sym("u", 2 * n_players)
    kappa = ca.SX.sym("kappa", 2) if constants else ca.SX(0, 1)
    w_goal, w_u = (kappa[0], kappa[1]) if constants else (1.0, 0.1)
    pos = [x[4 * i:4 * i + 2] for i in range(n_players)]
    vel = [x[4 * i + 2:4 * i + 4] for i in range(n_players)]
    acc = [u[2 * i:2 * i + 2] for i in range(n_players)]
    x_next = ca.vertcat(*[ca.vertcat(pos[i] + DT * vel[i] + 0.5 * DT ** 2 * acc[i],
                                     vel[i] + DT * acc[i]) for i in range(n_players)])
    stage = [DT * (0.1 * w_goal * ca.sumsqr(pos[i] - ca.DM(goals[i])) + w_u * ca.sumsqr(acc[i]))
             for i in range(n_players)]
    terminal = [w_goal * ca.sumsqr(pos[i] - ca.DM(goals[i])) + ca.sumsqr(vel[i])
                for i in range(n_players)]
    constraints = [Constraint(f"distance {i + 1}-{j + 1}",
                              min_distance ** 2 - ca.sumsqr(pos[i] - pos[j]), when="both")
                   for i in range(n_players) for j in range(i + 1, n_players)]
    if u_max is not None:
        constraints += [Constraint(f"actuator {i + 1}", ca.vertcat(acc[i] - u_max, -acc[i] - u_max),
                                   players=(i,)) for i in range(n_players)]
    problem = ILQProblem(x, u, ca.SX(0, 1), x_next, stage, terminal, [2] * n_players, horizon,
                         name=name, jit=jit, constants=kappa,
                         constant_values=np.array([1.0, 0.1]) if constants else np.zeros(0),
                         constraints=tuple(constraints))
    x0 = np.concatenate([np.r_[s, 0.0, 0.0] for s in starts])
    return problem, x0
