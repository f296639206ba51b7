"""Navigation with an uncertain goal (d = 2): a robot learns where a person is walking to.

Player 1, the person (certain), walks to its goal θ* = (g_x, g_y) in the plane and saves effort;
player 2, a delivery robot (uncertain), brings something to the person: it drives to the
hand-over point, the goal shifted by the known offset δ, keeps a comfortable distance from the
person on the way and saves effort. The robot estimates the goal from the person's observed
velocity: a Gaussian belief N(μ, Σ) over the two components, updated by the discrete Bayes
(Kalman) rule of paper Sec. V-B (a full 2 × 2 prior covariance Σ₀; likelihood covariance I), or
the gradient-MLE point estimate (``estimator: gradient_mle``). The person is a single integrator,
the robot a unicycle:

    ṗ^H = u^H,      ṗ^R_x = v cos ψ,  ṗ^R_y = v sin ψ,  ψ̇ = ω,  v̇ = a,

discretised by RK4 over ΔT. Costs (stage cost at t = 0..T−1, terminal cost at T):

    c^H = w_g ‖p^H − θ‖² + w_u ‖u^H‖²,                       c^H_T = w_T ‖p^H − θ‖²,
    c^R = w_m ‖p^R − θ − δ‖² + w_c exp(−‖p^R − p^H‖²/r²) + w_e (ω² + a²),
    c^R_T = w_T (‖p^R − θ − δ‖² + v²).

The unicycle makes the equilibrium nonlinear in θ (a goal to the left needs a turn the robot's
heading decides), so the learners' policy family matters (``solver.game.expansion``); the
proximity term couples the players. Every number is designed here (no paper gives this game):
ΔT = 0.2 s, T = 25 steps, the person at the origin, the robot at (−1, 1) heading east at
0.5 m/s, θ* = (4, 2), the robot's prior μ₀ = (3, 1) with Σ₀ = [[1, 0.3], [0.3, 0.5]].
"""

import casadi as ca
import numpy as np

from intentdemo import GaussianBelief, GradientMLE, ScenarioBuilder, ScenarioError

PARAMETERS = {
    "dt": 0.2,                  # s
    "horizon": 25,              # steps
    "x0": [0.0, 0.0, -1.0, 1.0, 0.5, 0.0],   # person (px, py), robot (px, py, vx, vy)
    "theta": [4.0, 2.0],        # the person's goal θ* = (g_x, g_y) (m)
    "estimator": "gaussian",    # the robot's estimator: gaussian or gradient_mle
    "prior_mean": [3.0, 1.0],   # Gaussian: μ₀; gradient MLE: θ̂₀
    "prior_cov": [[1.0, 0.3], [0.3, 0.5]],   # Gaussian: Σ₀ (symmetric positive definite)
    "mle_step": 0.15,           # gradient MLE: α
    "handover_offset": [0.0, -0.8],  # δ: the robot's hand-over point is θ + δ (m)
    "huber_length": 1.0,        # ℓ of the pseudo-Huber distances (m)
    "comfort_radius": 0.6,      # r (m)
    "goal_weight": 2.0,         # person: h(p^H − θ)
    "walk_effort_weight": 1.0,  # person: ‖u^H‖²
    "meet_weight": 2.0,         # robot: h(p^R − θ − δ)
    "comfort_weight": 2.0,      # robot: exp(−‖p^R − p^H‖²/r²)
    "drive_effort_weight": 1.0,  # robot: ‖a‖²
    "damping_weight": 0.5,      # robot: ‖v‖²
    "terminal_weight": 10.0,    # both: the terminal terms
}


def estimator(p):
    """The robot's estimator of the goal."""
    if p["estimator"] == "gaussian":
        return GaussianBelief(p["prior_mean"], np.asarray(p["prior_cov"], float))
    if p["estimator"] == "gradient_mle":
        return GradientMLE(step=p["mle_step"], initial=p["prior_mean"])
    raise ScenarioError(f"scenario 'navigation': parameter 'estimator' must be 'gaussian' or "
                        f"'gradient_mle', got {p['estimator']!r}")


def build(p):
    for key in ("comfort_radius", "huber_length"):
        if p[key] <= 0:
            raise ScenarioError(f"scenario 'navigation': parameter '{key}' must be > 0")
    sc = ScenarioBuilder("navigation", dt=p["dt"], horizon=p["horizon"])
    w = {key: sc.constant(key, p[key]) for key in PARAMETERS if key.endswith("_weight")}
    hx, hy = sc.state("hx hy", unit="m", label=["person x", "person y"])
    rx, ry, vx, vy = sc.state("rx ry vx vy", unit=["m", "m", "m/s", "m/s"],
                              label=["robot x", "robot y", "robot velocity x", "robot velocity y"])
    gx, gy = sc.intent("gx gy", unit="m", label=["goal x", "goal y"])
    ux, uy = sc.player("person", "vx vy", unit="m/s", label=["walking velocity x",
                                                             "walking velocity y"])
    ax_, ay = sc.player("robot", "ax ay", unit="m/s²", label=["acceleration x", "acceleration y"],
                        estimator=estimator(p))
    sc.continuous_dynamics([ux, uy, vx, vy, ax_, ay], method="rk4")
    ell, (dx, dy) = p["huber_length"], p["handover_offset"]

    def huber(ex, ey):  # pseudo-Huber distance ℓ²(√(1 + ‖e‖²/ℓ²) − 1): ‖e‖²/2 near 0, ℓ‖e‖ far
        return ell ** 2 * (ca.sqrt(1 + (ex ** 2 + ey ** 2) / ell ** 2) - 1)

    comfort = ca.exp(-((rx - hx) ** 2 + (ry - hy) ** 2) / p["comfort_radius"] ** 2)
    sc.cost("person", stage=w["goal_weight"] * huber(hx - gx, hy - gy)
            + w["walk_effort_weight"] * (ux ** 2 + uy ** 2),
            terminal=w["terminal_weight"] * ((hx - gx) ** 2 + (hy - gy) ** 2))
    sc.cost("robot", stage=w["meet_weight"] * huber(rx - gx - dx, ry - gy - dy)
            + w["comfort_weight"] * comfort + w["drive_effort_weight"] * (ax_ ** 2 + ay ** 2)
            + w["damping_weight"] * (vx ** 2 + vy ** 2),
            terminal=w["terminal_weight"] * ((rx - gx - dx) ** 2 + (ry - gy - dy) ** 2
                                             + vx ** 2 + vy ** 2))
    return sc.build(x0=p["x0"], theta=p["theta"])


#: the intent's components that are coordinates of the scene's plane (x, y): the figures draw the
#: robot's belief about the goal (its mean and 1σ ellipse) there
INTENT_IN_SCENE = ("gx", "gy")
COLORS = {"person": "#1f77b4", "robot": "#d62728"}


def scene(ax, theta, p):
    """The person's goals θ* and the robot's hand-over points θ* + δ."""
    dx, dy = p["handover_offset"]
    for k, (gx, gy) in enumerate(theta):
        ax.plot([gx], [gy], "P", color="k", ms=11, label="goal θ*" if k == 0 else None)
        ax.plot([gx + dx], [gy + dy], "x", color="0.4", ms=8, mew=2,
                label="hand-over point θ* + δ" if k == 0 else None)
    x0 = np.asarray(p["x0"], float)
    xs, ys = np.r_[theta[:, 0], x0[[0, 2]]], np.r_[theta[:, 1], x0[[1, 3]], theta[:, 1] + dy]
    ax.set(xlim=(xs.min() - 1.0, xs.max() + 1.5), ylim=(ys.min() - 1.0, ys.max() + 1.0),
           xlabel="x [m]", ylabel="y [m]")


def bodies(x, p):
    return {"person": (x["hx"], x["hy"]), "robot": (x["rx"], x["ry"])}


def draw(ax, x, theta, estimates, p):
    """The person, the robot (its velocity as an arrow) and the robot's estimate of the goal."""
    ax.plot([x["hx"]], [x["hy"]], "o", color=COLORS["person"], ms=9, label="person")
    ax.plot([x["rx"]], [x["ry"]], "s", color=COLORS["robot"], ms=9, label="robot")
    ax.arrow(x["rx"], x["ry"], 0.5 * x["vx"], 0.5 * x["vy"], width=0.03, color=COLORS["robot"],
             length_includes_head=True)
    gx, gy = estimates["robot"][:2]
    ax.plot([gx], [gy], "P", color=COLORS["robot"], mfc="none", ms=11, label="robot's estimate θ̂")
