"""
6. Writing your own scenario and YAML config
============================================

A scenario is a Python file with `PARAMETERS` (default numbers, overridable from a config) and
`build(p)`, which declares the game with CasADi symbols. Here: a *tug* game on a line. The
leader (player 1) wants the load at `goal` = θ*; the helper (uncertain) pushes too, towards where
it believes the goal is, and learns θ̂ from the leader's pushes. Nothing in the library changes.
"""

# %%
import json
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from intentdemo.cli import main

SCENARIO = '''
"""Tug: two players push a load along a line; the helper learns where the leader wants it."""
from intentdemo import GradientMLE, ScenarioBuilder

PARAMETERS = {"dt": 0.1, "horizon": 40, "x0": [0.0, 0.0], "theta": [2.0], "alpha": 0.5}

def build(p):
    sc = ScenarioBuilder("tug", dt=p["dt"], horizon=p["horizon"])
    pos, vel = sc.state("pos vel")
    goal, = sc.intent("goal")
    a1, = sc.player("leader", "push")
    a2, = sc.player("helper", "push", estimator=GradientMLE(step=p["alpha"], initial=[0.0]))
    sc.continuous_dynamics([vel, a1 + a2 - 0.5 * vel], method="rk4")
    sc.cost("leader", stage=(pos - goal) ** 2 + a1 ** 2, terminal=10 * (pos - goal) ** 2)
    sc.cost("helper", stage=(pos - goal) ** 2 + 3 * a2 ** 2, terminal=10 * (pos - goal) ** 2)
    return sc.build(x0=p["x0"], theta=p["theta"])
'''

CONFIG = """
scenario: tug.py          # a path, relative to this config file
parameters: {alpha: 0.5}
rho1: 1.0
rho2: 5.0
models: [active, passive, complete]
"""

# %%
# Write both files and run them exactly as `intentdemo run tug.yaml --out tug_run` would.

work = Path(tempfile.mkdtemp())
(work / "tug.py").write_text(SCENARIO)
(work / "tug.yaml").write_text(CONFIG)
assert main(["run", str(work / "tug.yaml"), "--out", str(work / "tug_run")]) == 0

# %%
# The results file has the same layout for every scenario (see the README).

results = json.loads((work / "tug_run" / "results.json").read_text())
fig, ax = plt.subplots(figsize=(6, 3.2))
for model in ("active", "passive"):
    run = results["models"][model]
    ax.plot(run["t"], [m[0] for m in run["estimate"]["helper"]["mean"]], label=model)
ax.plot(run["t"], [th[0] for th in run["theta_true"]], "k--", label="θ*")
ax.set(xlabel="time [s]", title="the helper's estimate of the goal")
ax.legend()
fig.tight_layout()
fig.savefig("06_your_own_scenario.png", dpi=100)
