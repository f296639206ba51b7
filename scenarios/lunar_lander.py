"""Assistive lunar lander (paper H2): a two-player LQ game with a point-estimate autopilot.

Player 1, the human pilot (certain), commands horizontal thrust and wants to land at x = θ*.
Player 2, the autopilot (uncertain), commands horizontal and vertical thrust: it brings the lander
down softly, saves fuel, and helps steer towards where it *believes* the human wants to land (its
point estimate θ̂, updated by the gradient-MLE rule of paper eq. (4)). Translational motion only,
no rotation, as in the paper: a planar double integrator under lunar gravity,

    ṗx = vx,  ṗy = vy,  v̇x = a_h + a_x,  v̇y = a_y − g,

discretised by RK4 over ΔT (exact for a double integrator with controls held over the step).

The authors' code for this experiment was never published, so **every number below is designed
here** (not from the paper or its code): g = 1.62 m/s² (the Moon's), ΔT = 0.2 s, T = 60 steps
(12 s), x₀ = (px, py, vx, vy) = (0, 30, 0, 0), θ̂₀ = 0 (the autopilot first assumes a vertical
landing), the cost weights in PARAMETERS, and the MLE step α = 0.3, chosen so that
2α max_t (∂π¹_t/∂θ)² ≈ 0.66 < 2: the step satisfies Proposition 1's condition at every t
(for the paper's α, which is 2α here, see intentdemo.model.estimators), and passive learning
reaches θ* within 5 % in about 10 steps, inside the 20 steps before the switch.
The paper fixes only the structure, ρ1 = 1, ρ2 = 4 and the θ* schedule 25 → 50 at t = 20 (the
H2 config).
"""

import matplotlib.patches

from intentdemo import GradientMLE, ScenarioBuilder

PARAMETERS = {
    "dt": 0.2,                 # s
    "horizon": 60,             # steps
    "gravity": 1.62,           # m/s²
    "x0": [0.0, 30.0, 0.0, 0.0],  # px, py, vx, vy
    "theta": [25.0],           # human's landing target θ* (m)
    "theta_hat0": [0.0],       # autopilot's initial estimate θ̂₀
    "mle_step": 0.3,           # α of the gradient-MLE update
    "human_goal_weight": 1.0,  # human: (px − θ)² per step
    "human_effort_weight": 1.0,  # human: a_h²
    "human_terminal_weight": 20.0,  # human: (px − θ)² + vx² at T
    "pilot_goal_weight": 0.5,  # autopilot: (px − θ̂)² per step
    "pilot_altitude_weight": 0.05,  # autopilot: py² per step (descend)
    "pilot_descent_weight": 1.0,  # autopilot: vy² per step (do not crash)
    "pilot_effort_weight": 1.0,  # autopilot: a_x² + a_y² per step (fuel)
    "pilot_terminal_weight": 20.0,  # autopilot: (px − θ̂)² + vx² + py² + vy² at T
}


def build(p):
    sc = ScenarioBuilder("lunar_lander", dt=p["dt"], horizon=p["horizon"])
    w = {key: sc.constant(key, p[key])        # the cost weights: constants κ (not structure)
         for key in PARAMETERS if key.endswith("_weight")}
    px, py, vx, vy = sc.state("px py vx vy", unit=["m", "m", "m/s", "m/s"],
                              label=["horizontal position", "altitude", "horizontal velocity",
                                     "vertical velocity"])
    goal, = sc.intent("x_goal", unit="m", label="landing target")
    a_h, = sc.player("human", "ax", unit="m/s²", label="horizontal thrust")
    a_x, a_y = sc.player("autopilot", "ax ay", unit="m/s²",
                         label=["horizontal thrust", "vertical thrust"],
                         estimator=GradientMLE(step=p["mle_step"], initial=p["theta_hat0"]))
    sc.continuous_dynamics([vx, vy, a_h + a_x, a_y - p["gravity"]], method="rk4")
    sc.cost("human",
            stage=w["human_goal_weight"] * (px - goal) ** 2 + w["human_effort_weight"] * a_h ** 2,
            terminal=w["human_terminal_weight"] * ((px - goal) ** 2 + vx ** 2))
    sc.cost("autopilot",
            stage=w["pilot_goal_weight"] * (px - goal) ** 2 + w["pilot_altitude_weight"] * py ** 2
            + w["pilot_descent_weight"] * vy ** 2 + w["pilot_effort_weight"] * (a_x ** 2 + a_y ** 2),
            terminal=w["pilot_terminal_weight"] * ((px - goal) ** 2 + vx ** 2 + py ** 2 + vy ** 2))
    return sc.build(x0=p["x0"], theta=p["theta"])


def scene(ax, theta, p):
    """The ground and a landing pad at each of the human's targets θ*."""
    ax.axhline(0, color="0.4", lw=1)
    for k, target in enumerate(theta[:, 0]):
        ax.plot([target - 2, target + 2], [0, 0], color="k", lw=4, solid_capstyle="butt",
                label="landing pad at θ*" if k == 0 else None)
    lo, hi = min(0.0, p["x0"][0], theta.min()), max(p["x0"][0], theta.max())
    ax.set(xlim=(lo - 10, hi + 15), ylim=(-3, p["x0"][1] + 5),
           xlabel="horizontal position px [m]", ylabel="altitude py [m]")


def bodies(x, p):
    return {"lander": (x["px"], x["py"])}


def draw(ax, x, theta, estimates, p):
    """The lander (a box with legs) and the autopilot's estimate θ̂ of the target on the ground."""
    px, py = x["px"], x["py"]
    ax.plot([estimates["autopilot"][0]], [0], "v", color="#9467bd", ms=10, label="θ̂ (autopilot)")
    ax.add_patch(matplotlib.patches.Rectangle((px - 1.5, py), 3, 2, color="0.3", label="lander"))
    ax.plot([px - 1.5, px - 2.5], [py, py - 1.2], color="0.3")
    ax.plot([px + 1.5, px + 2.5], [py, py - 1.2], color="0.3")
