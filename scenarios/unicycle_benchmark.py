"""Three-player unicycle game of the C++-vs-Julia iLQGames benchmark (12 states, 2+2+2 controls).

The "3P Unicycle General-Sum Game (12D)" of the reference C++ iLQGames (``timing`` branch), as
described implementation-independently in the project's benchmark spec. Three unicycles

    ṗxᵢ = vᵢ cos θᵢ,  ṗyᵢ = vᵢ sin θᵢ,  θ̇ᵢ = ωᵢ,  v̇ᵢ = aᵢ,     uᵢ = (ωᵢ, aᵢ),

discretised by classical RK4 with 2 sub-steps over ΔT = 0.1 s, cross near the origin. Player i
pays ½·10(ωᵢ² + aᵢ²), ½·30 vᵢ², the soft speed bounds ½·50·gap² outside [−0.05, 2], the
proximity ½·50(1.2 − dᵢⱼ)² to each other player while dᵢⱼ < 1.2, and the goal ½·300‖pᵢ − gᵢ‖²
at the last knot only.

**How the benchmark maps onto the builder's conventions.** The benchmark has N = 100 knots
k = 0..99, dynamics for k = 0..98, the plain sum J = Σ_{k=0}^{99} ℓ(k, x_k, u_k) (no dt factor,
no terminal function) and u₉₉ ≡ 0 (the solver never changes it). That is exactly a horizon
T = 99 here: the stage cost is ℓ without the goal terms at t = 0..98 (the goal window
t ≥ 9.85 s holds only at k = 99), and the terminal cost is ℓ(99, x₉₉, u = 0): speed, soft
bounds, proximity and goal (the control cost of u₉₉ = 0 is 0). No ΔT multiplies any cost.
The benchmark's "P₉₉ = 0, Z = Q₉₉ + 5I" is our terminal value with the ``state_regularization``
added at t = T too. The C++ code runs in float32; this runs in float64 (spec §8: the full solve
is path-sensitive, so compare costs of a fixed point, not iteration counts).

The builder needs an intent: θ = player 1's goal (gx₁, gy₁) = (3, 0). The benchmark itself is
the complete-information game at θ = θ* over the 12 physical states (:func:`benchmark_problem`).
"""

import casadi as ca
import numpy as np

from intentdemo import ScenarioBuilder
from intentdemo.model.discretize import discretize
from intentdemo.solvers.ilqgames import ILQGamesOptions
from intentdemo.solvers.problem import ILQProblem

PARAMETERS = {
    "dt": 0.1,               # s (kTimeStep)
    "horizon": 99,           # steps: knots k = 0..99
    "substeps": 2,           # RK4 sub-steps per ΔT
    "x0": [-3.0, 0.0, 0.0, 0.05, -0.1, 3.0, -np.pi / 2, 0.1, 0.1, -3.0, np.pi / 2, 0.1],
    "goals": [[3.0, 0.0], [-0.1, -3.0], [0.1, 3.0]],  # (gx, gy) per player; player 1's is θ*
    "control_weight": 10.0,  # ½·w(ω² + a²)
    "speed_weight": 30.0,    # ½·w v² (nominal speed 0)
    "speed_bounds": [-0.05, 2.0],
    "speed_bound_weight": 50.0,  # ½·w gap² outside the bounds
    "goal_weight": 300.0,    # ½·w ‖p − g‖² at the last knot
    "proximity_radius": 1.2,
    "proximity_weight": 50.0,  # ½·w (r − d)² while d < r
}

#: The benchmark's step rule and stopping test (spec §6) as iLQGames options.
BENCHMARK_OPTIONS = dict(max_iterations=1000, tolerance=0.1, initial_step=0.75, step_decrease=0.5,
                         max_backtracking=100, trust_region=2.0, state_regularization=5.0,
                         control_regularization=5.0)


def rate(x, u):
    """ẋ of the concatenated unicycles (state px, py, θ, v per player; u = (ω, a) each)."""
    out = []
    for i in range(x.numel() // 4):
        _, _, th, v = (x[4 * i + k] for k in range(4))
        out += [v * ca.cos(th), v * ca.sin(th), u[2 * i], u[2 * i + 1]]
    return ca.vertcat(*out)


def _costs(p, x, u, goals):
    """(stage, terminal) cost of each player (goals: (gx, gy) per player, player 1's may be the
    intent)."""
    N = x.numel() // 4
    lo, hi = p["speed_bounds"]
    r, wp = p["proximity_radius"], p["proximity_weight"]
    pos = [x[4 * i:4 * i + 2] for i in range(N)]
    stage, terminal = [], []
    for i in range(N):
        v = x[4 * i + 3]
        w, a = u[2 * i], u[2 * i + 1]
        common = 0.5 * p["speed_weight"] * v ** 2 \
            + ca.if_else(v < lo, 0.5 * p["speed_bound_weight"] * (v - lo) ** 2, 0) \
            + ca.if_else(v > hi, 0.5 * p["speed_bound_weight"] * (v - hi) ** 2, 0)
        for j in range(N):
            if j != i:
                d2 = ca.sumsqr(pos[i] - pos[j])
                common += ca.if_else(d2 < r ** 2, 0.5 * wp * (r - ca.sqrt(d2)) ** 2, 0)
        stage.append(0.5 * p["control_weight"] * (w ** 2 + a ** 2) + common)
        terminal.append(common + 0.5 * p["goal_weight"] * ca.sumsqr(pos[i] - goals[i]))
    return stage, terminal


def build(p):
    sc = ScenarioBuilder("unicycle_benchmark", dt=p["dt"], horizon=p["horizon"])
    x = ca.vertcat(*sc.state([f"{c}{i}" for i in (1, 2, 3) for c in ("px", "py", "theta", "v")],
                             unit=["m", "m", "rad", "m/s"] * 3))
    goal1 = ca.vertcat(*sc.intent("gx1 gy1", unit="m", label=["P1 goal x", "P1 goal y"]))
    u = ca.vertcat(*(ca.vertcat(*sc.player(f"P{i}", "omega a", unit=["rad/s", "m/s²"],
                                           label=["turn rate ω", "acceleration a"]))
                     for i in (1, 2, 3)))
    sc.continuous_dynamics(rate(x, u), method="rk4", substeps=p["substeps"])
    goals = [goal1] + [ca.DM(g) for g in p["goals"][1:]]
    for i, (stage, terminal) in enumerate(zip(*_costs(p, x, u, goals))):
        sc.cost(f"P{i + 1}", stage=stage, terminal=terminal)
    return sc.build(x0=p["x0"], theta=p["goals"][0])


def scene(ax, theta, p):
    """Every player's goal (player 1's is the intent θ*)."""
    goals = np.vstack([theta, p["goals"][1:]])
    ax.plot(goals[:, 0], goals[:, 1], "k*", ms=12, mfc="none", label="goals")
    ax.set(aspect="equal", xlabel="x [m]", ylabel="y [m]")


def bodies(x, p):
    return {f"P{i}": (x[f"px{i}"], x[f"py{i}"]) for i in (1, 2, 3)}


def benchmark_problem(scenario, *, euler: bool = False) -> ILQProblem:
    """The benchmark game over the 12 physical states at θ = θ* (RK4 map, exact Jacobians).

    ``euler=True`` gives the benchmark's linearisation model instead: x⁺ = x + ΔT·ẋ, whose
    Jacobians are the spec's A = I + ΔT ∂f/∂x, B = ΔT ∂f/∂u (pass it as ``linearization=``
    to :func:`intentdemo.solvers.ilqgames.solve_ilqgames`; rollouts always use the RK4 map).
    """
    sc = scenario
    theta = ca.DM(sc.theta_true)
    x_next = sc.x + sc.dt * rate(sc.x, sc.u) if euler else sc.x_next
    sub = lambda e: ca.substitute(e, sc.theta, theta)  # noqa: E731
    return ILQProblem(x=sc.x, u=sc.u, p=ca.SX(0, 1), x_next=x_next,
                      stage_costs=[sub(pl.stage_cost) for pl in sc.players],
                      terminal_costs=[sub(pl.terminal_cost) for pl in sc.players],
                      control_sizes=sc.control_sizes, horizon=sc.horizon,
                      name=f"{sc.name}{'_euler' if euler else ''}")


def benchmark_options(**overrides) -> ILQGamesOptions:
    """The spec's solver settings (initial step 0.75, halving, trust region 2, tolerance 0.1)."""
    return ILQGamesOptions(**{**BENCHMARK_OPTIONS, **overrides})


def n_player_problem(N: int, horizon: int | None = None, p: dict = PARAMETERS) -> tuple[ILQProblem, np.ndarray]:
    """The benchmark's game with N unicycles (the scaling benchmark): the same dynamics and
    costs, players spaced on a circle of radius 3 (evenly, each shifted by 0.2 sin i rad so no
    symmetry makes their equilibrium trivial) facing its centre at speed 0.1, each with the
    opposite point as its goal (so all of them meet near the centre). Returns the problem
    (4N states, 2N controls) and x₀."""
    x, u = ca.SX.sym("x", 4 * N), ca.SX.sym("u", 2 * N)
    f = ca.Function("rate", [x, u], [rate(x, u)])
    x_next = discretize(f, x, u, p["dt"], "rk4", p["substeps"])
    angles = 2 * np.pi * np.arange(N) / N + 0.2 * np.sin(np.arange(N))
    start = 3.0 * np.c_[np.cos(angles), np.sin(angles)]
    x0 = np.column_stack([start, angles + np.pi, np.full(N, 0.1)]).ravel()
    stage, terminal = _costs(p, x, u, [ca.DM(-s) for s in start])
    return ILQProblem(x=x, u=u, p=ca.SX(0, 1), x_next=x_next, stage_costs=stage,
                      terminal_costs=terminal, control_sizes=[2] * N,
                      horizon=horizon or p["horizon"], name=f"unicycle_{N}p"), x0
