"""Bi-manual pot lifting (paper H1): two arms, an LQ game with a point-estimate right arm.

Top-down view of a table: the pot's centre is the origin, its two handles are at (0, +h)
("upper") and (0, −h) ("lower"). The left arm (player 1, certain) starts left of the pot and
wants its end-effector at the lower handle, y-goal θ* = −h. The right arm (player 2, uncertain)
starts right of the pot and must take the *opposite* handle, y = −θ; it does not know θ* and
acts on its point estimate θ̂, which starts at θ̂₀ = 0 (the pot centre: "the left arm is going
for the middle") and follows the gradient-MLE update of paper eq. (4).

**Dynamics: single integrator**, ṗⁱ = uⁱ with uⁱ = (vⁱ_x, vⁱ_y) the end-effector velocity
command. The paper says "double integrator" but lists the state x = (p¹_x, p¹_y, p²_x, p²_y)
and velocity controls; that state and those controls *are* a single integrator, and commanding
end-effector velocities is how the arms are driven (a Cartesian velocity controller), so we
follow the listed state and controls. Euler is exact for it (u held over ΔT):
x⁺ = x + ΔT·u.

Costs (both players, quadratic, so the game is LQ and the foundation's exact path applies: one
Riccati pass solves the game for every θ, the demonstration problem is one exact LQR):

* distance to the target handle, w_goal·‖pⁱ − gⁱ(θ)‖² per step and w_term·‖pⁱ − gⁱ(θ)‖² at T,
  with g¹(θ) = (0, θ) and g²(θ) = (0, −θ) (player 2 evaluates it at θ̂);
* collision, w_coll·(p¹_y + p²_y)²: the quadratic (LQ) stand-in for arm–arm collision. It is
  zero when the end-effectors are at mirror heights about the pot's centre line (on opposite
  handles) and grows as both move to the same side (towards the same handle). It needs no θ,
  and it couples the players: each reacts to where the other arm is;
* high velocity, w_vel·‖uⁱ‖².

The authors' code for this experiment was never published, so **every number below is designed
here** (nothing is from the paper or its code): ΔT = 0.1 s and T = 30 (3 s: each action within
0.1 s, as the paper's hardware claim); h = 0.15 m (a 30 cm pot); starts p¹₀ = (−0.4, 0),
p²₀ = (0.4, 0) (both arms level with the pot centre, so neither handle is "closer" for either
arm and only θ decides the assignment); weights w_goal = 1, w_term = 10, w_coll = 0.5,
w_vel = 0.1 (m², m², m², (m/s)²·s² scale: velocities of ~1 m/s cost as much as 30 cm of error);
and the MLE step α = 0.015. With these weights ∂π¹_t/∂θ = (0, K_t), K_t ≈ 2.70 for t < 20
rising to 5.0 at t = T−1, so the passive error contracts by 1 − 2αK_t² ≈ 0.78 per step
(10 steps to 10 % of the initial error), and 2αK_t² ≤ 0.75 < 1 satisfies Proposition 1's
condition at every t (the paper's α is 2α here, see intentdemo.model.estimators).
"""

import matplotlib.patches
import numpy as np

from intentdemo import GradientMLE, ScenarioBuilder

PARAMETERS = {
    "dt": 0.1,                    # s
    "horizon": 30,                # steps
    "x0": [-0.4, 0.0, 0.4, 0.0],  # p¹_x, p¹_y (left arm), p²_x, p²_y (right arm), m
    "theta": [-0.15],             # θ*: the left arm's y-goal, the lower handle (m)
    "theta_hat0": [0.0],          # θ̂₀: the right arm's initial estimate, the pot centre
    "mle_step": 0.015,            # α of the gradient-MLE update
    "handle_x": 0.0,              # x of both handles (m)
    "goal_weight": 1.0,           # w_goal: ‖pⁱ − gⁱ‖² per step
    "terminal_weight": 10.0,      # w_term: ‖pⁱ − gⁱ‖² at T
    "collision_weight": 0.5,      # w_coll: (p¹_y + p²_y)² per step and at T
    "velocity_weight": 0.1,       # w_vel: ‖uⁱ‖² per step
}


def build(p):
    sc = ScenarioBuilder("bimanual", dt=p["dt"], horizon=p["horizon"])
    w = {key: sc.constant(key, p[key])        # the cost weights: constants κ (not structure)
         for key in PARAMETERS if key.endswith("_weight")}
    x1, y1, x2, y2 = sc.state("p1x p1y p2x p2y", unit="m",
                              label=["left arm x", "left arm y", "right arm x", "right arm y"])
    theta, = sc.intent("y_goal", unit="m", label="left arm's handle y")
    velocity = dict(unit="m/s", label=["x velocity", "y velocity"])
    vx1, vy1 = sc.player("left", "vx vy", **velocity)
    vx2, vy2 = sc.player("right", "vx vy", **velocity,
                         estimator=GradientMLE(step=p["mle_step"], initial=p["theta_hat0"]))
    sc.continuous_dynamics([vx1, vy1, vx2, vy2], method="euler")
    hx = p["handle_x"]
    dist1 = (x1 - hx) ** 2 + (y1 - theta) ** 2          # left arm to (hx, θ)
    dist2 = (x2 - hx) ** 2 + (y2 + theta) ** 2          # right arm to the opposite handle (hx, −θ)
    coll = w["collision_weight"] * (y1 + y2) ** 2
    sc.cost("left", stage=w["goal_weight"] * dist1 + coll + w["velocity_weight"] * (vx1 ** 2 + vy1 ** 2),
            terminal=w["terminal_weight"] * dist1 + coll)
    sc.cost("right", stage=w["goal_weight"] * dist2 + coll + w["velocity_weight"] * (vx2 ** 2 + vy2 ** 2),
            terminal=w["terminal_weight"] * dist2 + coll)
    return sc.build(x0=p["x0"], theta=p["theta"])


def scene(ax, theta, p):
    """Top view: the pot, its handles and the left arm's goal handle (x_h, θ*)."""
    h, hx = abs(p["theta"][0]), p["handle_x"]
    ax.add_patch(matplotlib.patches.Circle((hx, 0), 0.9 * h, color="0.88", label="pot"))
    ax.plot([hx, hx], [-h, h], "ks", ms=6, label="handles")
    ax.plot(np.full(len(theta), hx), theta[:, 0], "k*", ms=13, mfc="none",
            label="left arm's goal handle θ*")
    ax.set(xlim=(-0.5, 0.5), ylim=(-0.35, 0.35), aspect="equal", xlabel="x [m]", ylabel="y [m]")


def bodies(x, p):
    return {"left arm": (x["p1x"], x["p1y"]), "right arm": (x["p2x"], x["p2y"])}


def draw(ax, x, theta, estimates, p):
    """Both end-effectors and the right arm's guess −θ̂ of its own handle."""
    ax.plot([x["p1x"]], [x["p1y"]], "o", color="#1f77b4", ms=9, label="left arm (certain)")
    ax.plot([x["p2x"]], [x["p2y"]], "o", color="#d62728", ms=9, label="right arm")
    ax.axhline(-estimates["right"][0], color="#9467bd", ls=":", label="right arm's target −θ̂")
