"""Intersection with hard constraints: two cars and a pedestrian; car 2 learns car 1's desired speed.

Car 1 (player 1, certain) drives north in the lane x = +1.5, car 2 (uncertain) east in the lane
y = −1.5, and a pedestrian walks from the north-east corner across car 1's lane towards
(−4, 4): about the size of the reference C++ ``three_player_intersection`` (14 physical states,
6 controls; the game's x̃ = (x, θ) has 15). The cars are kinematic bicycles
x = (px, py, ψ, v, φ), u = (steering rate ω, acceleration a), wheelbase L; the pedestrian a
unicycle (px, py, ψ, v), u = (turn rate, acceleration); forward Euler over ΔT:

    p⁺ = p + ΔT v (cos ψ, sin ψ),  ψ⁺ = ψ + ΔT v tan φ / L,  v⁺ = v + ΔT a,  φ⁺ = φ + ΔT ω.

θ is car 1's desired speed. Costs (ΔT × stage, the state part also at T):

    car k:       lane_weight·offₖ² + heading_weight·Δψₖ² + speed_weight·(vₖ − v*ₖ)² + 2ωₖ² + 0.2aₖ² + φₖ²
                 (v*₁ = θ, v*₂ = ``car2_speed``; offₖ the lateral offset from the lane centre),
    pedestrian:  0.2‖p − (−4, 4)‖² + (v − 1.2)² + ω² + a²   (terminal 2‖p − (−4, 4)‖²).

Hard constraints (``sc.constraint``, docs/constraints.md), at every stage:

* ``distance i-j`` (shared, also at the end): ‖pᵢ − pⱼ‖ ≥ ``min_distance`` for every pair, as
  min_distance² − ‖pᵢ − pⱼ‖² ≤ 0;
* ``lane k``, ``speed k``, ``steering k`` (car k's own): |offₖ| ≤ ``lane_limit``,
  0 ≤ vₖ ≤ ``speed_limit``, |φₖ| ≤ ``steering_limit``; ``speed 3`` (the pedestrian's):
  v ≤ ``pedestrian_speed_limit``.

``hard_distance: false`` drops the distance constraints and ``collision_weight`` w > 0 adds the
soft alternative w·Σⱼ exp(−‖pᵢ − pⱼ‖²/r²) (r = ``min_distance``) to every player's stage cost:
``examples/08_constraints.py`` compares the two. Car 2 keeps a Gaussian belief N(μ₀, Σ₀) over θ
(``prior_mean``, ``prior_variance``; likelihood covariance I). At the defaults both cars reach
the crossing at t ≈ 1.75 s: the unconstrained equilibrium drives them into each other, the
constrained one keeps them 2 m apart.
"""

import casadi as ca
import numpy as np

from intentdemo import GaussianBelief, ScenarioBuilder

PARAMETERS = {
    "dt": 0.1,                        # s
    "horizon": 40,                    # steps
    "x0": [1.5, -12.0, np.pi / 2, 6.0, 0.0,          # car 1 at (1.5, −1.5) at t ≈ 1.75 s
           -9.2, -1.5, 0.0, 6.0, 0.0,                # car 2 there at t ≈ 1.78 s
           4.6, 4.0, np.pi, 1.2],                    # the pedestrian in car 1's lane at t ≈ 2.6 s
    "theta": [6.0],                   # car 1's desired speed θ* (m/s)
    "car2_speed": 6.0,                # car 2's desired speed (m/s)
    "prior_mean": [6.0],              # car 2's prior μ₀ over θ
    "prior_variance": 1.0,            # Σ₀
    "lane": 1.5,                      # lane centres: car 1 at x = +lane, car 2 at y = −lane (m)
    "wheelbase": 2.5,                 # L (m)
    "lane_weight": 1.0, "heading_weight": 2.0, "speed_weight": 0.5,
    "min_distance": 2.0,              # m, between every pair
    "lane_limit": 1.2,                # |offset| (m)
    "speed_limit": 8.0,               # car speed ≤ this (m/s), and ≥ 0
    "steering_limit": 0.5,            # |φ| (rad)
    "pedestrian_speed_limit": 2.0,    # m/s
    "hard_distance": True,            # the shared distance constraints
    "collision_weight": 0.0,          # w of the soft collision cost (0: none)
}

NAMES = ("car1", "car2", "pedestrian")
GOAL = (-4.0, 4.0)                    # the pedestrian's goal


def build(p):
    sc = ScenarioBuilder("intersection", dt=p["dt"], horizon=p["horizon"])
    cars = [sc.state(f"px{k} py{k} psi{k} v{k} phi{k}", unit=["m", "m", "rad", "m/s", "rad"],
                     label=[f"car {k} x", f"car {k} y", f"car {k} heading ψ", f"car {k} speed v",
                            f"car {k} steering φ"]) for k in (1, 2)]
    ped = sc.state("px3 py3 psi3 v3", unit=["m", "m", "rad", "m/s"],
                   label=["pedestrian x", "pedestrian y", "pedestrian heading ψ",
                          "pedestrian speed v"])
    speed1, = sc.intent("speed1", unit="m/s", label="car 1's desired speed")
    car = dict(unit=["rad/s", "m/s²"], label=["steering rate ω", "acceleration a"])
    controls = [sc.player("car1", "omega a", **car),
                sc.player("car2", "omega a", **car,
                          estimator=GaussianBelief(p["prior_mean"], p["prior_variance"])),
                sc.player("pedestrian", "omega a", unit=["rad/s", "m/s²"],
                          label=["turn rate ω", "acceleration a"])]
    dt, L = p["dt"], p["wheelbase"]
    x_next = []
    for (px, py, psi, v, phi), (omega, a) in zip(cars, controls):
        x_next += [px + dt * v * ca.cos(psi), py + dt * v * ca.sin(psi),
                   psi + dt * v * ca.tan(phi) / L, v + dt * a, phi + dt * omega]
    px, py, psi, v = ped
    x_next += [px + dt * v * ca.cos(psi), py + dt * v * ca.sin(psi), psi + dt * controls[2][0],
               v + dt * controls[2][1]]
    sc.discrete_dynamics(x_next)

    w = {key: sc.constant(key, p[key]) for key in ("lane_weight", "heading_weight", "speed_weight",
                                                   "collision_weight")}
    lanes = [(cars[0][0] - p["lane"], cars[0][2] - np.pi / 2), (cars[1][1] + p["lane"], cars[1][2])]
    positions = [ca.vertcat(*cars[0][:2]), ca.vertcat(*cars[1][:2]), ca.vertcat(*ped[:2])]
    d2 = p["min_distance"] ** 2

    def collision(i):
        if p["collision_weight"] == 0:
            return 0
        return w["collision_weight"] * sum(ca.exp(-ca.sumsqr(positions[i] - positions[j]) / d2)
                                           for j in range(3) if j != i)

    for k, (name, desired) in enumerate(zip(NAMES[:2], (speed1, p["car2_speed"]))):
        (offset, heading), (omega, a) = lanes[k], controls[k]
        track = (w["lane_weight"] * offset ** 2 + w["heading_weight"] * heading ** 2
                 + w["speed_weight"] * (cars[k][3] - desired) ** 2)
        sc.cost(name, stage=dt * (track + 2.0 * omega ** 2 + 0.2 * a ** 2 + cars[k][4] ** 2
                                  + collision(k)), terminal=track)
    goal = ca.DM(GOAL)
    omega, a = controls[2]
    sc.cost("pedestrian", stage=dt * (0.2 * ca.sumsqr(positions[2] - goal) + (ped[3] - 1.2) ** 2
                                      + omega ** 2 + a ** 2 + collision(2)),
            terminal=2.0 * ca.sumsqr(positions[2] - goal))

    if p["hard_distance"]:
        for i in range(3):
            for j in range(i + 1, 3):
                sc.constraint(f"distance {i + 1}-{j + 1}",
                              d2 - ca.sumsqr(positions[i] - positions[j]), when="both")
    for k, name in enumerate(NAMES[:2]):
        offset, v, phi = lanes[k][0], cars[k][3], cars[k][4]
        sc.constraint(f"lane {k + 1}", [offset - p["lane_limit"], -offset - p["lane_limit"]],
                      players=name)
        sc.constraint(f"speed {k + 1}", [v - p["speed_limit"], -v], players=name)
        sc.constraint(f"steering {k + 1}", [phi - p["steering_limit"], -phi - p["steering_limit"]],
                      players=name)
    sc.constraint("speed 3", ped[3] - p["pedestrian_speed_limit"], players="pedestrian")
    return sc.build(x0=p["x0"], theta=p["theta"])


COLORS = {"car1": "#1f77b4", "car2": "#d62728", "pedestrian": "#2ca02c"}


def scene(ax, theta, p):
    """The two lanes and the crossing."""
    lane = p["lane"]
    ax.axvline(lane, color="0.7", lw=8, zorder=0)
    ax.axhline(-lane, color="0.7", lw=8, zorder=0)
    ax.set(xlim=(-12, 12), ylim=(-14, 10), aspect="equal", xlabel="x [m]", ylabel="y [m]")


def bodies(x, p):
    return {name: (x[f"px{k}"], x[f"py{k}"]) for k, name in enumerate(NAMES, start=1)}


def draw(ax, x, theta, estimates, p):
    """The cars and the pedestrian, each with a circle of radius min_distance / 2 (two circles
    touch when the distance constraint is active)."""
    angle = np.linspace(0.0, 2 * np.pi, 60)
    for k, name in enumerate(NAMES, start=1):
        px, py, psi = x[f"px{k}"], x[f"py{k}"], x[f"psi{k}"]
        r = p["min_distance"] / 2
        ax.plot(px + r * np.cos(angle), py + r * np.sin(angle), color=COLORS[name], lw=1)
        ax.arrow(px, py, np.cos(psi), np.sin(psi), width=0.15, color=COLORS[name],
                 length_includes_head=True, label=name)
