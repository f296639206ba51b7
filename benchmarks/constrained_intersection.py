"""A three-player intersection game with hard constraints, close in size to the reference C++
``three_player_intersection`` (14 states, 6 controls): the constrained benchmark's game
(:func:`intentdemo.benchmarks.suite.constrained_rows`) and a test game, defined at the
:class:`~intentdemo.solvers.problem.ILQProblem` level."""

import casadi as ca
import numpy as np

from intentdemo.solvers.constraints import Constraint
from intentdemo.solvers.problem import ILQProblem

#: the solver settings of the benchmark (``ConstrainedGameOptions`` fields)
OPTIONS = dict(initial_step=0.5, initial_penalty=100.0)

LANE = 1.5                      # lane centres: car 1 northbound at x = +LANE, car 2 eastbound at y = −LANE


def intersection(horizon=40, min_distance=2.0, jit=False, dt=0.1):
    """Two cars (kinematic bicycles x = (px, py, θ, v, φ), u = (steering rate ω, acceleration a))
    crossing each other's lane and a pedestrian (unicycle (px, py, θ, v), u = (turn rate,
    acceleration)) crossing car 1's, n = 14, m = 6. Costs: lane keeping, heading, speed
    tracking, effort; the pedestrian its goal. Constraints: a shared minimum distance between
    every pair (stage and terminal); private lane limits (|offset| ≤ 1.2 m), speed limits
    (0 ≤ v ≤ v_max) and steering limits (|φ| ≤ 0.5) of each car, the pedestrian's speed limit."""
    x, u = ca.SX.sym("x", 14), ca.SX.sym("u", 6)
    cars, ped = [x[0:5], x[5:10]], x[10:14]
    L = 2.5                                                # wheelbase (m)
    steps = []
    for k, c in enumerate(cars):
        w, a = u[2 * k], u[2 * k + 1]
        px, py, th, v, phi = (c[i] for i in range(5))
        steps.append(ca.vertcat(px + dt * v * ca.cos(th), py + dt * v * ca.sin(th),
                                th + dt * v * ca.tan(phi) / L, v + dt * a, phi + dt * w))
    px, py, th, v = (ped[i] for i in range(4))
    steps.append(ca.vertcat(px + dt * v * ca.cos(th), py + dt * v * ca.sin(th), th + dt * u[4],
                            v + dt * u[5]))
    x_next = ca.vertcat(*steps)
    speed = (6.0, 6.0)                                     # desired speeds of the cars (m/s)
    lanes = [(cars[0][0] - LANE, cars[0][2] - np.pi / 2), (cars[1][1] + LANE, cars[1][2])]
    stage, terminal = [], []
    for k, c in enumerate(cars):
        offset, heading = lanes[k]
        track = 1.0 * offset ** 2 + 2.0 * heading ** 2 + 0.5 * (c[3] - speed[k]) ** 2
        stage.append(dt * (track + 2.0 * u[2 * k] ** 2 + 0.2 * u[2 * k + 1] ** 2 + c[4] ** 2))
        terminal.append(track)
    goal = ca.DM([-4.0, 4.0])
    stage.append(dt * (0.2 * ca.sumsqr(ped[0:2] - goal) + (ped[3] - 1.2) ** 2
                       + u[4] ** 2 + u[5] ** 2))
    terminal.append(2.0 * ca.sumsqr(ped[0:2] - goal))
    positions = [cars[0][0:2], cars[1][0:2], ped[0:2]]
    constraints = [Constraint(f"distance {i + 1}-{j + 1}",
                              min_distance ** 2 - ca.sumsqr(positions[i] - positions[j]), when="both")
                   for i in range(3) for j in range(i + 1, 3)]
    for k, c in enumerate(cars):
        offset, _ = lanes[k]
        constraints += [Constraint(f"lane {k + 1}", ca.vertcat(offset - 1.2, -offset - 1.2),
                                   players=(k,)),
                        Constraint(f"speed {k + 1}", ca.vertcat(c[3] - 8.0, -c[3]), players=(k,)),
                        Constraint(f"steering {k + 1}", ca.vertcat(c[4] - 0.5, -c[4] - 0.5),
                                   players=(k,))]
    constraints.append(Constraint("speed 3", ped[3] - 2.0, players=(2,)))
    problem = ILQProblem(x, u, ca.SX(0, 1), x_next, stage, terminal, [2, 2, 2], horizon,
                         name="intersection", jit=jit, constraints=tuple(constraints))
    x0 = np.array([LANE, -12.0, np.pi / 2, 6.0, 0.0,          # at (LANE, −LANE) at t ≈ 1.75 s
                   -9.2, -LANE, 0.0, 6.0, 0.0,               # … at t ≈ 1.78 s
                   4.6, 4.0, np.pi, 1.2])                    # crossing car 1's lane at t ≈ 2.6 s
    return problem, x0
