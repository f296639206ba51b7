"""Furniture moving (paper H4): a human and a robot carry a table; the robot learns the human's angle.

Player 1, the human (certain), wants the table at angle ψ = θ* and to save effort; player 2, the
robot (uncertain), wants its handle at the known destination (the origin), the table at the
angle it *believes* the human wants, and to save effort. The robot keeps a Gaussian belief
N(μ, Σ) over θ, updated by the discrete Bayes (Kalman) rule of paper Sec. V-B from the human's
observed velocity (likelihood covariance I). Each player commands its handle's (v_x, v_y).

State x = (p^R_x, p^R_y, ψ): robot handle and table angle. The table is a rigid rod of length L
from the robot's handle to the human's, so the angle rate is

    ψ̇ = ((u^H_y − u^R_y) cos ψ + (u^R_x − u^H_x) sin ψ) / L,

discretised by RK4 with 2 substeps per ΔT (as the authors' simulator). ``authors_angle_sign``
flips the sign of the cos term, as in the authors' final script (not the rigid rod).

Costs (the authors' weights σ = 2, care = 4; stage cost at t = 0..T−1, its state part also at T):

    c^H = 4(ψ − θ)² + 2‖u^H‖²,        c^R = ‖p^R‖² + 4(ψ − θ)² + 2‖u^R‖².

Differences from the authors' code (see the project's notes): the human's handle position is
not a state — in their code it only relaxes towards the rod end and feeds back into neither the
dynamics of (p^R, ψ) nor any cost, so dropping it changes no solution; players are numbered as
in the paper (human = player 1); the prior variance is 0.4 for both θ* (their θ* = 0.3 script
used 0.3); the belief update is the discrete Kalman step, not an RK4-integrated rate.
Paper values: θ* ∈ {0.3, 1.1}, ψ₀ = 0.6, μ₀ = 0.1, Σ₀ = 0.4, ρ1 = 1, ρ2 = 0, ΔT = 0.1, T = 20.
The robot start: the authors' code starts at p^R₀ = (2, −2) with their angle sign, which is this
rigid rod with ψ measured clockwise (the mirror image y → −y, under which costs and the Kalman
update are invariant): their experiment is p^R₀ = (2, +2) here, the start of the H4 configs. The
default x0 keeps (2, −2), the other side (a different experiment, see the reproduce report's
sensitivity panel).
"""

import casadi as ca
import numpy as np

from intentdemo import GaussianBelief, ScenarioBuilder

PARAMETERS = {
    "dt": 0.1,                  # s
    "horizon": 20,              # steps
    "rod_length": 1.0,          # L (m)
    "x0": [2.0, -2.0, 0.6],     # p^R_x, p^R_y, ψ₀
    "theta": [1.1],             # human's desired table angle θ* (rad)
    "prior_mean": [0.1],        # robot's prior μ₀
    "prior_variance": 0.4,      # robot's prior Σ₀
    "angle_weight": 4.0,        # both players: (ψ − θ)²
    "effort_weight": 2.0,       # both players: ‖u‖²
    "destination_weight": 1.0,  # robot: ‖p^R‖² (destination at the origin)
    "authors_angle_sign": False,  # True: the authors' (u^R_y − u^H_y) cos ψ term
}


def build(p):
    sc = ScenarioBuilder("furniture", dt=p["dt"], horizon=p["horizon"])
    w = {key: sc.constant(key, p[key])        # the cost weights: constants κ (not structure)
         for key in PARAMETERS if key.endswith("_weight")}
    prx, pry, psi = sc.state("pR_x pR_y psi", unit=["m", "m", "rad"],
                             label=["robot handle x", "robot handle y", "table angle ψ"])
    angle, = sc.intent("angle", unit="rad", label="desired table angle")
    velocity = dict(unit="m/s", label=["handle x velocity", "handle y velocity"])
    uhx, uhy = sc.player("human", "vx vy", **velocity)
    urx, ury = sc.player("robot", "vx vy", **velocity,
                         estimator=GaussianBelief(p["prior_mean"], p["prior_variance"]))
    cos_sign = -1.0 if p["authors_angle_sign"] else 1.0
    psi_rate = (cos_sign * (uhy - ury) * ca.cos(psi) + (urx - uhx) * ca.sin(psi)) / p["rod_length"]
    sc.continuous_dynamics([urx, ury, psi_rate], method="rk4", substeps=2)
    angle_cost = w["angle_weight"] * (psi - angle) ** 2
    robot_state_cost = w["destination_weight"] * (prx ** 2 + pry ** 2) + angle_cost
    sc.cost("human", stage=angle_cost + w["effort_weight"] * (uhx ** 2 + uhy ** 2),
            terminal=angle_cost)
    sc.cost("robot", stage=robot_state_cost + w["effort_weight"] * (urx ** 2 + ury ** 2),
            terminal=robot_state_cost)
    return sc.build(x0=p["x0"], theta=p["theta"])


def scene(ax, theta, p):
    """The robot's destination (the origin) and a frame holding the start and the destination."""
    ax.plot([0], [0], "k+", ms=14, mew=2, label="robot's destination")
    x0, L = p["x0"], p["rod_length"]
    ax.set(xlim=(min(x0[0], 0) - 0.5, max(x0[0], 0) + L + 0.5),
           ylim=(min(x0[1], 0) - 0.5, max(x0[1], 0) + L + 0.5),
           aspect="equal", xlabel="x [m]", ylabel="y [m]")


def bodies(x, p):
    """The robot's handle (a state) and the human's, a rod length L away at the angle ψ."""
    L, rx, ry, psi = p["rod_length"], x["pR_x"], x["pR_y"], x["psi"]
    return {"robot handle": (rx, ry), "human handle": (rx + L * np.cos(psi), ry + L * np.sin(psi))}


def pose(ax, x, color, p):
    """The table at one instant, as a faint rod from the robot's handle to the human's."""
    L, (rx, ry, psi) = p["rod_length"], (x["pR_x"], x["pR_y"], x["psi"])
    ax.plot([rx, rx + L * np.cos(psi)], [ry, ry + L * np.sin(psi)], color=color, lw=0.8, alpha=0.5,
            zorder=1)


def draw(ax, x, theta, estimates, p):
    """The table as a rod from the robot's handle to the human's, with θ* and the robot's belief
    mean drawn as directions from the robot's handle."""
    L, (rx, ry, psi) = p["rod_length"], (x["pR_x"], x["pR_y"], x["psi"])
    ax.plot([rx, rx + L * np.cos(psi)], [ry, ry + L * np.sin(psi)], color="#8c564b", lw=6,
            solid_capstyle="round", label="table")
    for angle, style, color, label in ((theta[0], "--", "k", "θ* (human)"),
                                       (estimates["robot"][0], ":", "#9467bd", "μ (robot)")):
        ax.plot([rx, rx + L * np.cos(angle)], [ry, ry + L * np.sin(angle)], ls=style, color=color,
                label=label)
    ax.plot([rx], [ry], "o", color="#d62728", label="robot")
    ax.plot([rx + L * np.cos(psi)], [ry + L * np.sin(psi)], "o", color="#1f77b4", label="human")
