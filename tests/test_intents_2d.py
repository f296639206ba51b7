"""Intents of any dimension (issue 24): the tensor-product grid family, its accuracy against games
solved directly, the navigation game end to end, metrics per component, the 2-D fit, and the
bad inputs of a d ≥ 2 intent.

Independent references: a numpy polynomial the bicubic/tricubic Hermite must reproduce exactly,
games solved directly at θ̂ (iLQGames to 1e-9), numpy errors per component."""

import itertools
import json

import numpy as np
import pytest

from intentdemo import load_scenario
from intentdemo.cli import main
from intentdemo.experiment.config import load_config
from intentdemo.experiment.metrics import estimate_metrics
from intentdemo.experiment.pipeline import prepare, run_experiment
from intentdemo.games.equilibrium import GameOptions, game_problem, solve_game
from intentdemo.games.family import PolicyFamily, grid_ranges, learner_families, mixed_derivatives
from intentdemo.io.catalog import config_folder
from intentdemo.solvers.policy import AffinePolicy

GRID = dict(expansion="grid", theta_gain="implicit", grid_nodes=3, grid_sigmas=2.0, grid_predictor="tangent")


@pytest.fixture(scope="module")
def navigation():
    sc = load_scenario("navigation")
    return sc, game_problem(sc)


@pytest.fixture(scope="module")
def grid_family(navigation):
    sc, pr = navigation
    fam, = learner_families(sc, GameOptions(**GRID), pr)
    return fam


# -- the interpolant ------------------------------------------------------------------------------

def synthetic_family(f, grad, axes, T=2):
    """A family whose nodes' laws are f(θ) (no x-dependence, n = 1) with slopes ∇f: the tensor
    Hermite of f (mixed derivatives from the slopes, as the grid builds them)."""
    d, n = len(axes), 1
    shape = tuple(len(a) for a in axes)
    nodes, slopes = [], []
    for theta in itertools.product(*axes):
        theta = np.array(theta)
        u, g = np.atleast_1d(f(theta)), np.atleast_2d(grad(theta))      # (m,), (m, d)
        P = np.zeros((T, u.size, n + d))
        P[:, :, n:] = -g
        nodes.append(AffinePolicy(np.tile(np.r_[0.0, theta], (T, 1)), np.tile(u, (T, 1)), P))
        slopes.append(np.tile(g, (T, 1, 1)))
    mixed = mixed_derivatives(shape, [np.asarray(a, float) for a in axes], np.array(slopes))
    return PolicyFamily(nodes, n, shape, mixed)


def test_tensor_hermite_reproduces_bicubic_polynomials_exactly():
    """Every polynomial of degree ≤ 3 in each of θ1, θ2 whose slopes are quadratic in the other
    component (so that the central differences of the slopes are its exact mixed derivative) is
    reproduced to rounding inside the grid, on an uneven grid, in two of its outputs."""
    c = np.random.default_rng(0).normal(size=10)

    def f(t):
        a, b = t
        p = c[0] + c[1] * a + c[2] * b + c[3] * a**2 + c[4] * b**2 + c[5] * a * b + c[6] * a**3 \
            + c[7] * b**3 + c[8] * a**2 * b + c[9] * a * b**2
        return np.array([p, 2 * p - 1])

    def grad(t):
        a, b = t
        ga = c[1] + 2 * c[3] * a + c[5] * b + 3 * c[6] * a**2 + 2 * c[8] * a * b + c[9] * b**2
        gb = c[2] + 2 * c[4] * b + c[5] * a + 3 * c[7] * b**2 + c[8] * a**2 + 2 * c[9] * a * b
        return np.array([[ga, gb], [2 * ga, 2 * gb]])

    fam = synthetic_family(f, grad, [[-1.0, 0.0, 0.5, 2.0], [0.0, 1.0, 3.0]])
    assert fam.shape == (4, 3) and fam.mixed.shape == (12, 2, 2)
    for theta in np.random.default_rng(1).uniform([-1, 0], [2, 3], size=(50, 2)):
        assert np.allclose(fam(1, [0.3], theta), f(theta), rtol=0, atol=1e-11)


def test_tensor_hermite_in_three_dimensions_and_c1():
    """d = 3 (tricubic, mixed derivatives of order 2 and 3): a polynomial of degree ≤ 2 in each
    component is reproduced exactly; a non-polynomial f is interpolated C¹ (slopes from the two
    sides of a knot agree) and exactly at the nodes."""
    c = np.random.default_rng(2).normal(size=27)
    powers = list(itertools.product(range(3), repeat=3))

    def f(t):
        return np.array([sum(ck * np.prod(np.power(t, p)) for ck, p in zip(c, powers))])

    def grad(t):
        g = np.zeros(3)
        for ck, p in zip(c, powers):
            for a in range(3):
                if p[a]:
                    q = list(p)
                    q[a] -= 1
                    g[a] += ck * p[a] * np.prod(np.power(t, q))
        return g[None, :]

    axes = [[0.0, 1.0, 2.0], [0.0, 0.5, 1.0], [-1.0, 0.2, 1.0]]
    fam = synthetic_family(f, grad, axes)
    for theta in np.random.default_rng(3).uniform([0, 0, -1], [2, 1, 1], size=(30, 3)):
        assert np.allclose(fam(0, [0.0], theta), f(theta), atol=1e-10)
    g = synthetic_family(lambda t: np.array([np.sin(t[0]) * np.exp(t[1]) * np.cos(t[2])]),
                         lambda t: np.array([[np.cos(t[0]) * np.exp(t[1]) * np.cos(t[2]),
                                              np.sin(t[0]) * np.exp(t[1]) * np.cos(t[2]),
                                              -np.sin(t[0]) * np.exp(t[1]) * np.sin(t[2])]]), axes)
    for theta in itertools.product(*axes):
        assert abs(g(0, [0.0], theta)[0] - np.sin(theta[0]) * np.exp(theta[1]) * np.cos(theta[2])) < 1e-14
    h, knot = 1e-6, np.array([1.0, 0.3, 0.2])               # on the knot θ1 = 1, inside in θ2, θ3
    for a in range(3):
        e = np.eye(3)[a]
        left = (g(0, [0.0], knot) - g(0, [0.0], knot - h * e)) / h
        right = (g(0, [0.0], knot + h * e) - g(0, [0.0], knot)) / h
        assert abs(left - right)[0] < 1e-4


# -- the navigation game's grid ----------------------------------------------------------------

def relative_errors(sc, fam, direct):
    """max_t |πʳ(x_t; θ̂) − uʳ_t(θ̂)| / max |uʳ| along each directly solved game (the robot's rows)."""
    rows = sc.control_slices()[1]
    scale = max(np.abs(g.result.U[:, rows]).max() for g in direct.values())
    return {th: np.abs(fam.along(g.result.X[:, :sc.n], th)[:, rows] - g.result.U[:, rows]).max() / scale
            for th, g in direct.items()}


def test_grid_family_in_2d_is_exact_at_its_nodes_and_within_2_percent(navigation, grid_family):
    """3 × 3 nodes over μ₀ ± 2σ₀ per component: exact at the nodes; at 20 random θ̂ in the region
    the robot's action along the game solved directly at θ̂ is within 2 % of its largest control."""
    sc, pr = navigation
    fam = grid_family
    assert fam.shape == (3, 3) and fam.report["solves"] == 9 and fam.report["fallbacks"] == 0
    for node in fam.nodes:
        u = fam.along(node.x_ref[:, :sc.n], node.x_ref[0, sc.n:])
        assert np.max(np.abs(u - node.u_ref)) < 1e-12
    R = grid_ranges(sc, [1], GameOptions(**GRID))
    thetas = [tuple(t) for t in np.random.default_rng(4).uniform(R[:, 0], R[:, 1], size=(20, 2))]
    direct = {th: solve_game(sc, theta=th, options=GameOptions(tolerance=1e-9), problem=pr) for th in thetas}
    assert all(g.result.converged for g in direct.values())
    errors = relative_errors(sc, fam, direct)
    assert max(errors.values()) < 0.02
    assert max(errors.values()) > 1e-4           # the game is nonlinear in θ: the test can fail


def test_grid_tolerance_bisects_until_the_estimate_is_met(navigation):
    """From 2 × 2 nodes, bisections are kept where their estimate exceeds tolerance / d; the
    family returned meets the tolerance at random θ̂, and the estimate is reported."""
    sc, pr = navigation
    fam, = learner_families(sc, GameOptions(**GRID | dict(grid_nodes=2, grid_tolerance=0.02)), pr)
    rep = fam.report
    assert fam.shape == (3, 3) and rep["error_estimate"] <= 0.02 and len(rep["bisections"]) == 4
    assert [b["bisected"] for b in rep["bisections"]] == [True, True, False, False]
    R = grid_ranges(sc, [1], GameOptions(**GRID))
    thetas = [tuple(t) for t in np.random.default_rng(5).uniform(R[:, 0], R[:, 1], size=(8, 2))]
    direct = {th: solve_game(sc, theta=th, options=GameOptions(tolerance=1e-9), problem=pr) for th in thetas}
    assert max(relative_errors(sc, fam, direct).values()) < 0.02


def test_grid_tolerance_in_1d_furniture():
    """d = 1 with grid_tolerance (furniture, from 3 knots): bisected to 9 knots, the estimate ≤ 2 %,
    and the robot's action error at random θ̂ within 2 % of its largest control."""
    sc = load_scenario("furniture")
    pr = game_problem(sc)
    opt = GameOptions(expansion="grid", theta_gain="implicit", grid_nodes=3, grid_tolerance=0.02,
                      grid_predictor="tangent")
    fam, = learner_families(sc, opt, pr)
    assert fam.shape == (9,) and fam.report["error_estimate"] <= 0.02
    R = grid_ranges(sc, [1], opt)
    direct = {(th,): solve_game(sc, theta=[th], options=GameOptions(tolerance=1e-9), problem=pr)
              for th in np.random.default_rng(6).uniform(*R[0], size=10)}
    assert max(relative_errors(sc, fam, direct).values()) < 0.02


def test_grid_tolerance_in_1d_platooning():
    """d = 1 with grid_tolerance on platooning (h3_platooning.yaml's half steps, ±2σ₀, from K = 9):
    kept at 9 knots (the estimate ≤ 2 %), both AVs' action errors at random θ̂ within 2 % of their
    largest control."""
    cfg = load_config(config_folder() / "h3_platooning.yaml")
    sc = load_scenario("platooning", cfg.parameters)
    pr = game_problem(sc)
    # the neighbour predictor: from the tangent one's start (θ = 1 extrapolated to 0.5) iLQGames
    # reaches another equilibrium (Σ|U| 43.68 against 39.67) for 2 of 8 perturbations of that
    # start by 1e-14 (measured on main and on this branch alike), and then the grid refines
    opt = GameOptions(**cfg.solver.game.__dict__ | dict(expansion="grid", theta_gain="implicit", grid_sigmas=2.0,
                                                       grid_tolerance=0.02, grid_predictor="neighbour"))
    fam = learner_families(sc, opt, pr)[0]
    assert fam.shape == (9,) and fam.report["error_estimate"] <= 0.02 and fam.report["solves"] == 17
    R = grid_ranges(sc, [1, 2], opt)
    tight = GameOptions(**opt.__dict__ | dict(tolerance=1e-9, theta_gain="lq"))
    direct = {(th,): solve_game(sc, theta=[th], options=tight, problem=pr)
              for th in np.random.default_rng(7).uniform(*R[0], size=6)}
    assert all(g.result.converged for g in direct.values())
    for j in (1, 2):
        rows = sc.control_slices()[j]
        scale = max(np.abs(g.result.U[:, rows]).max() for g in direct.values())
        error = max(np.abs(fam.along(g.result.X[:, :sc.n], th)[:, rows] - g.result.U[:, rows]).max()
                    for th, g in direct.items())
        assert error / scale < 0.02


def test_tangent_predictor_gives_the_same_family_with_fewer_iterations(navigation, grid_family):
    """Continuation changes where the corrector starts, not the fixed point it converges to."""
    sc, pr = navigation
    neighbour, = learner_families(sc, GameOptions(**GRID | dict(grid_predictor="neighbour")), pr)
    assert grid_family.report["iterations"] < neighbour.report["iterations"]
    assert np.max(np.abs(grid_family.flat() - neighbour.flat())) < 1e-4


# -- the navigation configs end to end ---------------------------------------------------------

@pytest.fixture(scope="module")
def d2_run():
    return run_experiment(load_config(config_folder() / "d2_navigation.yaml"))


def test_d2_config_runs_and_reports_the_grid(d2_run, tmp_path):
    res = d2_run
    assert all(d.level != "error" for d in res.diagnostics)
    timing = res.to_dict()["timing"]
    assert timing["expansion_grid"]["shape"] == [3, 3] and len(timing["expansion_nodes"]) == 9
    assert all(len(th) == 2 for th in timing["expansion_nodes"])
    # executed actions are the family at the belief mean (θ* for complete)
    fam, sc = res.families[0], res.scenario
    rows = sc.control_slices()[1]
    for model in ("active", "passive", "complete"):
        run = res.runs[model]
        for t in (0, 11, 12, 24):
            assert np.allclose(run.u[t, rows], fam(t, run.x[t], run.means[t, 0])[rows], atol=1e-12)
    assert res.runs["passive"].covs.shape == (26, 1, 2, 2)
    assert abs(res.runs["passive"].covs[-1, 0, 0, 1]) > 1e-3        # a correlated 2 × 2 belief


def test_d2_family_along_the_executed_paths(d2_run):
    """Along the executed active and passive runs, the family at (x_t, θ̂_t) is within 2 % of the
    robot's largest control of the law of the game solved directly at θ̂_t, evaluated at x_t."""
    res = d2_run
    sc, fam, pr = res.scenario, res.families[0], game_problem(res.scenario)
    rows = sc.control_slices()[1]
    worst = 0.0
    for model in ("active", "passive"):
        run = res.runs[model]
        for t in range(0, sc.horizon, 4):
            game = solve_game(sc, theta=run.means[t, 0], options=GameOptions(tolerance=1e-9), problem=pr)
            u = game.policy(t, np.concatenate([run.x[t], run.means[t, 0]]))[rows]
            scale = np.abs(game.result.U[:, rows]).max()
            worst = max(worst, np.abs(fam(t, run.x[t], run.means[t, 0])[rows] - u).max() / scale)
    assert worst < 0.02


def test_metrics_per_component(d2_run):
    """Per component: |θ̂_a − θ*_a| against numpy, the segments of the switch in g_y only."""
    run = d2_run.runs["active"]
    m = estimate_metrics(run, ["robot"], 0.1)["robot"]
    err = np.abs(run.means[:, 0, :] - run.theta_true)
    for a, q in enumerate(("gx", "gy")):
        c = m["components"][q]
        assert c["segment_starts"] == [0, 12]
        assert np.isclose(c["cumulative_squared_error"], np.sum(err[:, a] ** 2))
        assert np.isclose(c["max_error"][1], err[12:, a].max()) and np.isclose(c["final_error"], err[-1, a])
        assert np.allclose(c["end_error"], [err[11, a], err[25, a]])
        assert np.isclose(c["final_std"], np.sqrt(run.covs[-1, 0, a, a]))
        for k, (s, e) in enumerate(((0, 12), (12, 26))):
            hits = np.nonzero(err[s:e, a] <= 0.1 * err[s, a])[0]
            assert c["steps_to_reach"][k] == (int(hits[0]) if hits.size else None)
    assert np.isclose(m["cumulative_squared_error"],
                      np.sum(np.linalg.norm(run.means[:, 0, :] - run.theta_true, axis=1) ** 2))


def test_mle_config_runs():
    res = run_experiment(load_config(config_folder() / "d2_navigation_mle.yaml"))
    assert all(d.level != "error" for d in res.diagnostics) and res.runs["active"].covs is None
    assert res.families[0].shape == (3, 3)


def test_fit_recovers_a_2d_prior_mean_and_covariance_noise_free(tmp_path):
    """Noise-free passive run of learners N((3.5, 1.6), [[0.8, 0.2], [0.2, 0.6]]): the fit from the
    demonstrator's model recovers the 2-D mean and the 2 × 2 covariance to 1e-6, every entry
    identified."""
    cfg = load_config(config_folder() / "inference_validation_navigation.yaml",
                      {"sweep": {}, "noise.sigma": {}, "models": ["passive"], "fit.models": ["passive"]})
    res = run_experiment(cfg)
    fit = res.fits["passive"]
    assert fit["converged"] and not fit["diagnostics"]["unidentifiable"]
    truth = {"robot.prior_mean[0]": 3.5, "robot.prior_mean[1]": 1.6, "robot.prior_cov[0,0]": 0.8,
             "robot.prior_cov[0,1]": 0.2, "robot.prior_cov[1,1]": 0.6}
    for name, value in truth.items():
        assert abs(fit["parameters"][name]["value"] - value) < 1e-6, name


def test_sweep_over_one_component_of_theta_star(tmp_path):
    from intentdemo.studies.sweep import plan
    cfg = load_config(config_folder() / "d2_navigation_goal_sweep.yaml")
    points = plan(cfg, "d2_navigation_goal_sweep.yaml")
    assert [p.config["parameters"]["theta"] for p in points] == [[4.0, v] for v in cfg.sweep.grid["parameters.theta[1]"]]
    with pytest.raises(Exception, match=r"key 'parameters.theta\[2\]': scenario parameter 'theta' is a list of 2"):
        plan(load_config(config_folder() / "d2_navigation_goal_sweep.yaml",
                         {"sweep.grid": {"parameters.theta[2]": [1.0]}}), "x")


# -- bad input ----------------------------------------------------------------------------------
NAV = "scenario: navigation\nplots: false\nmodels: [passive]\n"
BAD = {
    "θ* schedule of dimension 1": (NAV + "theta_schedule: [{t: 0, theta: [4.0]}]\n",
                                   ["key 'theta_schedule[0]'", "theta has 1 entries, the scenario's θ has 2"]),
    "x0 of the wrong size": (NAV + "parameters: {x0: [0, 0, 0]}\n", ["key 'parameters.x0'", "6 entries"]),
    "θ* of dimension 3": (NAV + "parameters: {theta: [1, 2, 3]}\n", ["key 'parameters.theta'", "2 entries"]),
    "prior of dimension 1": (NAV + "parameters: {prior_mean: [3.0]}\n", ["key 'parameters.prior_mean'", "2 entries"]),
    "prior covariance not symmetric": (NAV + "parameters: {prior_cov: [[1.0, 0.5], [0.2, 1.0]]}\n",
                                       ["key 'parameters.prior_cov'", "symmetric positive definite 2×2",
                                        "not symmetric"]),
    "prior covariance indefinite": (NAV + "parameters: {prior_cov: [[1.0, 2.0], [2.0, 1.0]]}\n",
                                    ["key 'parameters.prior_cov'", "eigenvalues"]),
    "grid_range of one component": (NAV + "solver: {game: {expansion: grid, grid_range: [0.0, 1.0]}}\n",
                                    ["key 'solver.game.grid_range'", "d = 2", "(2, 2)", "[[lo, hi], [lo, hi]]"]),
    "grid_range not pairs": (NAV + "solver: {game: {expansion: grid, grid_range: [[0, 1], [2]]}}\n",
                             ["key 'solver.game.grid_range'", "[lo, hi] with lo < hi"]),
    "learner prior of dimension 1": (NAV + "learners: {robot: {prior_mean: [1.0]}}\n",
                                     ["key 'learners.robot.prior_mean'", "shape (2,)"]),
    "learner covariance 3 × 3": (NAV + "learners: {robot: {prior_cov: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]}}\n",
                                 ["key 'learners.robot.prior_cov'", "shape (2, 2)"]),
    "learner covariance indefinite": (NAV + "learners: {robot: {prior_cov: [[1, 2], [2, 1]]}}\n",
                                      ["key 'learners.robot'", "symmetric positive definite"]),
    "grid predictor unknown": (NAV + "solver: {game: {grid_predictor: spline}}\n",
                               ["key 'solver.game.grid_predictor'", "neighbour, tangent"]),
    "grid tolerance 1": (NAV + "solver: {game: {grid_tolerance: 1.0}}\n", ["key 'solver.game.grid_tolerance'", "[0, 1)"]),
}


@pytest.mark.parametrize("case", BAD)
def test_bad_input_of_a_2d_intent(tmp_path, capsys, case):
    text, words = BAD[case]
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text(text)
    assert main(["run", str(cfg), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    for w in [str(cfg)] + words:
        assert w in err, f"{w!r} not in {err!r}"
    assert not any(tmp_path.rglob("results.json"))


def test_a_grid_beyond_the_node_limit_is_refused(tmp_path, capsys):
    """11 × 11 nodes > grid_max_nodes = 100: refused after the game at θ* (whose time gives the
    estimate), naming d, the count and the time; a bisection beyond the limit likewise."""
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text(NAV + "solver: {game: {expansion: grid, grid_nodes: 11}}\n")
    assert main(["run", str(cfg), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    for w in (str(cfg), "key 'solver.game.grid_max_nodes'", "121 nodes for d = 2 (gx × gy)", " s a node)",
              "more than grid_max_nodes = 100"):
        assert w in err, w
    sc = load_scenario("navigation")
    with pytest.raises(Exception, match=r"bisected along gx .* needs 15 nodes for d = 2"):
        learner_families(sc, GameOptions(**GRID | dict(grid_nodes=3, grid_tolerance=1e-6, grid_max_nodes=12)))


def test_results_json_records_the_grid(tmp_path, d2_run):
    d2_run.config.plots = False
    d2_run.save(tmp_path / "out")
    grid = json.loads((tmp_path / "out" / "results.json").read_text())["timing"]["expansion_grid"]
    assert grid["shape"] == [3, 3] and grid["predictor"] == "tangent" and len(grid["axes"]) == 2


def test_prepare_builds_the_belief_system_for_the_family_shape():
    setup = prepare(load_config(config_folder() / "d2_navigation.yaml"), "test")
    assert setup.system.family_shape == (3, 3)
    assert setup.params.shape[1] == setup.system.n_p


def test_theta_gains_in_two_directions(navigation):
    """implicit = fd in both directions of θ to 1e-6 (relative), shape (T, m, 2)."""
    sc, pr = navigation
    opt = GameOptions(tolerance=1e-12, max_iterations=500)
    K = {m: solve_game(sc, options=opt, problem=pr, theta_gain_method=m).gain.K for m in ("implicit", "fd")}
    assert K["implicit"].shape == (sc.horizon, 4, 2)
    for a in range(2):
        assert np.max(np.abs(K["implicit"][..., a] - K["fd"][..., a])) < 1e-6 * np.max(np.abs(K["fd"][..., a]))


def test_prior_family_in_2d_is_the_first_order_expansion_at_the_prior_mean(navigation):
    sc, pr = navigation
    fam, = learner_families(sc, GameOptions(expansion="prior", theta_gain="implicit"), pr)
    assert fam.size == 1 and np.allclose(fam.thetas, [[3.0, 1.0]])
    node, dth = fam.nodes[0], np.array([0.2, -0.1])
    u = fam(3, node.x_ref[3, :sc.n], np.array([3.0, 1.0]) + dth)
    assert np.allclose(u, node.u_ref[3] - node.P[3, :, sc.n:] @ dth, atol=1e-12)


def test_the_scene_draws_the_belief_ellipses(tmp_path, d2_run):
    """Where θ is a position (INTENT_IN_SCENE), the scene has each learning model's 1σ ellipse at
    t = 0, the switch and T; the ellipse's axes are those of the 2 × 2 covariance."""
    from matplotlib.patches import Ellipse

    from intentdemo.figures.run import PlotData, figure_scene
    from intentdemo.io.results import load_results
    d2_run.config.plots = False
    d2_run.save(tmp_path / "run")
    fig = figure_scene(PlotData(load_results(tmp_path / "run")))
    ellipses = [p for p in fig.axes[0].patches if isinstance(p, Ellipse)]
    assert len(ellipses) == 2 * 3                            # active, passive × t = 0, 12, 25
    cov = d2_run.runs["active"].covs[12, 0]
    lam = np.linalg.eigvalsh(cov)
    widths = sorted((e.width, e.height) for e in ellipses)
    assert any(np.allclose(sorted(w), 2 * np.sqrt(lam)) for w in widths)
