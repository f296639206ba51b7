"""The constrained benchmark's game: the shipped intersection scenario (two kinematic bicycles and a
pedestrian, hard distance, lane, speed and steering constraints; ``scenarios/intersection.py``) as
the complete-information game over x̃ = (x, θ), close in size to the reference C++
``three_player_intersection`` (14 physical states and θ, 6 controls)."""

import numpy as np

from intentdemo.games.equilibrium import game_problem
from intentdemo.model.scenario import load_scenario

#: the solver settings of the benchmark (``ConstrainedGameOptions`` fields; the config's)
OPTIONS = dict(initial_step=0.5, initial_penalty=100.0)


def intersection(horizon=40, min_distance=2.0, jit=False, **parameters):
    """The game (an ILQProblem with its constraints) and x̃₀ = (x₀, θ*) of the intersection
    scenario at these parameters (default: θ* = 6 m/s, both cars at the crossing together)."""
    sc = load_scenario("intersection", dict(parameters, horizon=horizon, min_distance=min_distance))
    return game_problem(sc, jit=jit), np.concatenate([sc.x0, sc.theta_true])
