import os
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))
os.environ.setdefault("MPLBACKEND", "Agg")

#: the rest of a test scenario's ``build(p)`` after ``sc = ScenarioBuilder(...)``: a one-state
#: game of two players, the second learning θ (scenario files written by the tests)
TINY_GAME = """\
    x, = sc.state("x")
    th, = sc.intent("th")
    a, = sc.player("a", "u")
    b, = sc.player("b", "u", estimator=GradientMLE(0.1, [0.0]))
    sc.discrete_dynamics([x + a + b])
    sc.cost("a", stage=(x - th) ** 2 + a ** 2)
    sc.cost("b", stage=(x - th) ** 2 + b ** 2)
    return sc.build(x0=[0.0], theta=[1.0])
"""

#: a scenario file whose game breaks down at its first rollout (NaN dynamics): a solver failure,
#: raised, where a game that merely does not converge is an invalid result
BROKEN_GAME = """\
import casadi as ca
from intentdemo import GradientMLE, ScenarioBuilder
PARAMETERS = {}
def build(p):
    sc = ScenarioBuilder("broken", dt=0.1, horizon=6)
""" + TINY_GAME.replace("x + a + b", "x + a + b + ca.sqrt(-1 - x ** 2)")
