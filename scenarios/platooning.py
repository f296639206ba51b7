"""Three-vehicle platooning (paper H3): a human lead car guides two AVs towards its target lane.

Player 1, the human driver (certain), wants both AVs in lane θ* (a lateral x-coordinate; lanes run
along +y, forward heading ψ = π/2). Players 2 and 3, the AVs (uncertain), each keep their own
Gaussian belief N(μʲ, Σʲ) over θ*, updated by the discrete Bayes (Kalman) rule of paper Sec. V-B
from the human's observed (ω¹, a¹) (likelihood covariance I). Each car is a unicycle
x^i = (p_x, p_y, ψ, v), u^i = (ω, a) (turn rate, acceleration):

    ṗ_x = v cos ψ,  ṗ_y = v sin ψ,  ψ̇ = ω,  v̇ = a     (12-D joint state, RK4, 2 substeps per ΔT).

Costs (stage cost at t = 0..T−1, its state part also at T; the authors' weights 15 and 20):

    c¹ = 15 Σ_{j=2,3} (p^j_x − θ)² + (ψ¹ − π/2)² + ‖u¹‖²,
    cʲ = 20 (p^j_x − p^{l(j)}_x)² + (ψʲ − π/2)² + ‖uʲ‖² + w Σ_{k≠j} exp(−‖p^j − p^k‖² / r²),

the paper's four AV items: follow the leader's lane, forward orientation, effort, and a smooth
collision penalty (weight w = ``collision_weight``, length r = ``collision_radius``; the
authors' code has none, w = 0 reproduces that). The leader l(j) is the human for both AVs, as
the paper states (``av3_follows: av2`` gives the authors' chain, AV3 following AV2).

``min_gap`` g > 0 adds a hard minimum gap between the human's car and each AV (``sc.constraint``,
shared by the two cars of the pair, at every stage and at the end): ‖p¹ − pʲ‖ ≥ g, as
g² − ‖p¹ − pʲ‖² ≤ 0 (``gap av2``, ``gap av3``); 0 (the default) declares none. At the nominal
start the human's car and AV2 close to 0.63 m without it.

Numbers from the authors' single run: x₀ = car 1 (0, 1.5, π/2, 1.5), car 2 (1, 0.5, π/2, 1.5),
car 3 (1, 0, π/2, 1.5); priors μ₀ = 1, Σ₀ = 1 for both AVs (the authors' single runs set AV2's
Σ₀ to θ*, a typo fixed here); θ* = 0.3; ρ1 = 1, ρ2 = 0; ΔT = 0.1, T = 40.

Randomised starts of the regret sweep: ``start_seed`` ≥ 0 draws, with numpy's
``default_rng(start_seed)``, x₀ = nominal + U(−0.4, 0) on all 12 components and then
μ²₀, μ³₀ ~ U(0.9, 1.0) independently (Σ₀ = 1), as the authors' sweep; −1 keeps the nominal start.
"""

import numpy as np

import casadi as ca

from intentdemo import GaussianBelief, ScenarioBuilder, ScenarioError

PARAMETERS = {
    "dt": 0.1,                  # s
    "horizon": 40,              # steps
    "x0": [0.0, 1.5, np.pi / 2, 1.5, 1.0, 0.5, np.pi / 2, 1.5, 1.0, 0.0, np.pi / 2, 1.5],
    "theta": [0.3],             # human's target lane θ* (lateral position)
    "prior_mean": [1.0],        # both AVs' prior μ₀ (nominal start)
    "prior_variance": 1.0,      # both AVs' prior Σ₀
    "guidance_weight": 15.0,    # human: (p^j_x − θ)² for each AV
    "follow_weight": 20.0,      # AV: (p^j_x − p^leader_x)²
    "heading_weight": 1.0,      # every car: (ψ − π/2)²
    "effort_weight": 1.0,       # every car: ω² + a²
    "collision_weight": 1.0,    # AV: w·exp(−d²/r²) per other car (0 = the authors' code)
    "collision_radius": 0.3,    # r (m)
    "av3_follows": "human",     # "human" (paper) or "av2" (the authors' code)
    "min_gap": 0.0,             # hard minimum gap (m) between the human's car and each AV (0: none)
    "start_seed": -1,           # −1: nominal start; ≥ 0: seeded random start of the sweep
    "start_offset_range": [-0.4, 0.0],  # x₀ = nominal + U(lo, hi) per component
    "start_prior_range": [0.9, 1.0],    # μ₀ ~ U(lo, hi) per AV
}

CARS = ("human", "av2", "av3")


def random_start(p):
    """(x₀, [μ²₀, μ³₀]) for ``start_seed`` (the nominal start and prior for −1)."""
    x0, mu0 = np.asarray(p["x0"], float), [np.asarray(p["prior_mean"], float)] * 2
    if p["start_seed"] < 0:
        return x0, mu0
    rng = np.random.default_rng(p["start_seed"])
    x0 = x0 + rng.uniform(*p["start_offset_range"], size=x0.size)
    return x0, [rng.uniform(*p["start_prior_range"], size=1) for _ in range(2)]


def build(p):
    if p["av3_follows"] not in ("human", "av2"):
        raise ScenarioError(f"scenario 'platooning': parameter 'av3_follows' must be 'human' or "
                            f"'av2', got {p['av3_follows']!r}")
    for key in ("start_offset_range", "start_prior_range"):
        if not p[key][0] <= p[key][1]:
            raise ScenarioError(f"scenario 'platooning': parameter '{key}' needs lo ≤ hi, "
                                f"got {p[key]}")
    if p["collision_radius"] <= 0:
        raise ScenarioError("scenario 'platooning': parameter 'collision_radius' must be > 0")
    x0, mu0 = random_start(p)
    sc = ScenarioBuilder("platooning", dt=p["dt"], horizon=p["horizon"])
    w = {key: sc.constant(key, p[key])        # the cost weights: constants κ (not structure)
         for key in PARAMETERS if key.endswith("_weight")}
    cars = [sc.state(f"px{i} py{i} psi{i} v{i}", unit=["m", "m", "rad", "m/s"],
                     label=[f"{car} lateral px", f"{car} along-road py", f"{car} heading ψ",
                            f"{car} speed v"])
            for i, car in zip((1, 2, 3), CARS)]
    lane, = sc.intent("lane", unit="m", label="target lane (lateral position)")
    unicycle = dict(unit=["rad/s", "m/s²"], label=["turn rate ω", "acceleration a"])
    controls = [sc.player("human", "omega a", **unicycle)]
    for j, name in ((0, "av2"), (1, "av3")):
        controls.append(sc.player(name, "omega a", **unicycle,
                                  estimator=GaussianBelief(mu0[j], p["prior_variance"])))
    rate = []
    for (px, py, psi, v), (omega, a) in zip(cars, controls):
        rate += [v * ca.cos(psi), v * ca.sin(psi), omega, a]
    sc.continuous_dynamics(rate, method="rk4", substeps=2)

    def own(i):  # heading and effort terms of car i: (state part, control part)
        omega, a = controls[i]
        return (w["heading_weight"] * (cars[i][2] - np.pi / 2) ** 2,
                w["effort_weight"] * (omega ** 2 + a ** 2))

    heading, effort = own(0)
    human = w["guidance_weight"] * sum((cars[j][0] - lane) ** 2 for j in (1, 2)) + heading
    sc.cost("human", stage=human + effort, terminal=human)
    leader = {1: 0, 2: 0 if p["av3_follows"] == "human" else 1}
    for j in (1, 2):
        heading, effort = own(j)
        collision = sum(ca.exp(-((cars[j][0] - cars[k][0]) ** 2 + (cars[j][1] - cars[k][1]) ** 2)
                               / p["collision_radius"] ** 2) for k in range(3) if k != j)
        av = (w["follow_weight"] * (cars[j][0] - cars[leader[j]][0]) ** 2 + heading
              + w["collision_weight"] * collision)
        sc.cost(CARS[j], stage=av + effort, terminal=av)
    if p["min_gap"] < 0:
        raise ScenarioError("scenario 'platooning': parameter 'min_gap' must be ≥ 0 (0: none)")
    if p["min_gap"] > 0:
        for j in (1, 2):
            sc.constraint(f"gap {CARS[j]}", p["min_gap"] ** 2 - (cars[0][0] - cars[j][0]) ** 2
                          - (cars[0][1] - cars[j][1]) ** 2, players=["human", CARS[j]],
                          when="both")
    return sc.build(x0=x0, theta=p["theta"])


COLORS = {"human": "#1f77b4", "av2": "#d62728", "av3": "#2ca02c"}


def scene(ax, theta, p):
    """The target lane θ* (the road runs along +y; the along-road range follows the paths)."""
    for k, lane in enumerate(theta[:, 0]):
        ax.axvline(lane, color="k", ls="--", lw=1, label="target lane θ*" if k == 0 else None)
    ax.set(xlim=(-0.6, 1.6), xlabel="lateral position px [m]", ylabel="along-road position py [m]")


def bodies(x, p):
    return {car: (x[f"px{i}"], x[f"py{i}"]) for i, car in enumerate(CARS, start=1)}


def draw(ax, x, theta, estimates, p):
    """The three cars (heading arrows) and each AV's belief mean of the target lane."""
    for i, name in enumerate(CARS, start=1):
        px, py, psi = x[f"px{i}"], x[f"py{i}"], x[f"psi{i}"]
        ax.arrow(px, py, 0.25 * np.cos(psi), 0.25 * np.sin(psi), width=0.04, color=COLORS[name],
                 length_includes_head=True)
        ax.plot([px], [py], "o", color=COLORS[name], label=name)
        if name in estimates:
            ax.axvline(estimates[name][0], color=COLORS[name], ls=":", lw=1,
                       label=f"{name}'s belief mean μ")
    ys = [x[f"py{i}"] for i in (1, 2, 3)]
    ax.set_ylim(min(ys) - 1, max(ys) + 1)
