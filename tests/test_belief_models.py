"""Beyond the first-order belief model (solver.game.theta_gain, solver.game.expansion).

θ-gains: the implicit derivative of the iLQGames fixed point (its tangent sweep and its GMRES
fallback) equals central differences of re-solves on the nonlinear games, while −P_θ does not;
on LQ games all four methods agree.
Families: the grid is exact at its nodes, C¹ in θ̂, converges to the directly solved equilibria
as K grows, and the simulation and the demonstration problem use the same family.
"""

import numpy as np
import pytest

from intentdemo import ConfigError, load_scenario
from intentdemo.experiment.config import load_config
from intentdemo.experiment.pipeline import prepare, run_experiment
from intentdemo.games.family import learner_families
from intentdemo.games.equilibrium import GameOptions, solve_game

from reference import toy_game

TIGHT = dict(tolerance=1e-12, max_iterations=2000)


def gains(sc, **options):
    opt = GameOptions(**{**TIGHT, **options})
    return {m: solve_game(sc, options=opt, theta_gain_method=m)
            for m in ("lq", "implicit", "implicit_gmres", "fd")}


def rel(a, b):
    return np.max(np.abs(a - b)) / np.max(np.abs(b))


@pytest.mark.parametrize("name, options", [("furniture", {}), ("platooning", {"initial_step": 0.5})])
def test_implicit_theta_gain_is_the_derivative_of_the_equilibrium(name, options):
    """implicit = fd to 1e-6 relative; −P_θ is off by more than 1 % (the first-order model)."""
    sol = gains(load_scenario(name), **options)
    K = {m: s.gain.K for m, s in sol.items()}
    assert K["implicit"].shape == K["lq"].shape == (sol["lq"].result.U.shape[0],
                                                     sol["lq"].result.U.shape[1], 1)
    assert rel(K["implicit"], K["fd"]) < 1e-6 and rel(K["implicit_gmres"], K["fd"]) < 1e-6
    assert rel(K["lq"], K["fd"]) > 1e-2
    assert sol["implicit"].gain.residual < 1e-9          # the fixed point it holds at
    sc = load_scenario(name)
    for i in range(len(sc.players)):                     # the policy carries the chosen gain
        rows = sc.control_slices()[i]
        assert np.array_equal(sol["implicit"].theta_gain(sc, i), K["implicit"][:, rows])


@pytest.mark.parametrize("sc", [load_scenario("lunar_lander"), toy_game(0.0, 1.0)],
                         ids=["lunar_lander", "toy_lq"])
def test_all_theta_gains_agree_on_lq_games(sc):
    sol = gains(sc)
    K = {m: s.gain.K for m, s in sol.items()}
    scale = np.max(np.abs(K["lq"]))
    for m in ("implicit", "implicit_gmres", "fd"):
        assert np.max(np.abs(K[m] - K["lq"])) <= 1e-10 * scale, m


def test_theta_gain_from_yaml_and_bad_values(tmp_path):
    path = tmp_path / "cfg.yaml"
    path.write_text("scenario: furniture\nsolver: {game: {theta_gain: implicit}}\n")
    assert load_config(path).solver.game.theta_gain == "implicit"
    path.write_text("scenario: furniture\nsolver: {game: {theta_gain: exact}}\n")
    with pytest.raises(ConfigError, match=r"cfg.yaml: key 'solver.game.theta_gain': unknown value 'exact'"):
        load_config(path)
    with pytest.raises(ConfigError, match="unknown theta_gain 'exact'"):
        solve_game(load_scenario("furniture"), theta_gain_method="exact")


# -- policy families (solver.game.expansion) ----------------------------------------------------

def family_error(sc, family, direct, rows):
    """max |πʲ(x; θ̂) − ūʲ_t(θ̂)| along the directly solved equilibria at θ̂, at t = 0 and over t."""
    at0 = overall = 0.0
    for th, g in direct.items():
        u = np.array([family(t, g.result.X[t, :sc.n], [th])[rows] for t in range(sc.horizon)])
        err = np.abs(u - g.result.U[:, rows])
        at0, overall = max(at0, err[0].max()), max(overall, err.max())
    return at0, overall


def test_grid_family_interpolates_the_equilibria_and_improves_with_K():
    """Furniture (robot's prior N(0.1, 0.4), grid ±3σ): exact at the nodes, and the error against
    games solved directly at θ̂ (same x₀) falls as K grows, at x₀ faster than along the path."""
    sc = load_scenario("furniture")
    rows = sc.control_slices()[1]
    opt = GameOptions(theta_gain="implicit", expansion="grid", tolerance=1e-9)
    direct = {th: solve_game(sc, theta=[th], options=opt) for th in (-1.25, -0.4, 0.55, 1.3)}
    errors = []
    for K in (3, 5, 9):
        fam, = learner_families(sc, GameOptions(**{**opt.__dict__, "grid_nodes": K}))
        assert fam.size == K and np.allclose(fam.thetas[[0, -1], 0], 0.1 + np.array([-3, 3]) * 0.4**0.5)
        for node in fam.nodes:                                  # exact at every node
            th = node.x_ref[0, sc.n:]
            u = np.array([fam(t, node.x_ref[t, :sc.n], th) for t in range(sc.horizon)])
            assert np.max(np.abs(u - node.u_ref)) < 1e-12
        errors.append(family_error(sc, fam, direct, rows))
    at0, overall = np.array(errors).T
    assert np.all(np.diff(at0) < 0) and np.all(np.diff(overall) < 0)
    assert overall[-1] < 0.02 and at0[-1] < 1e-3


def test_family_is_c1_in_theta_hat():
    sc = load_scenario("furniture")
    fam, = learner_families(sc, GameOptions(expansion="grid", grid_nodes=3, theta_gain="implicit"))
    x, node, h = sc.x0, fam.thetas[1, 0], 1e-7
    left, mid, right = (fam(5, x, [node + s * h]) for s in (-1, 0, 1))
    assert np.max(np.abs(right - left)) < 1e-5                    # continuous
    slope_l, slope_r = (mid - fam(5, x, [node - 1e-4])) / 1e-4, (fam(5, x, [node + 1e-4]) - mid) / 1e-4
    assert np.max(np.abs(slope_l - slope_r)) < 1e-3 * max(1, np.max(np.abs(slope_l)))


def test_prior_family_does_not_see_theta_star():
    fams = [learner_families(load_scenario("furniture", {"theta": [th]}), GameOptions(expansion="prior"))
            for th in (0.3, 1.1)]
    assert np.array_equal(fams[0][0].flat(), fams[1][0].flat())
    assert np.allclose(fams[0][0].thetas, 0.1)


def grid_run(tmp_path, expansion, scenario="furniture", extra=""):
    path = tmp_path / f"{expansion}.yaml"
    path.write_text(f"scenario: {scenario}\nsolver: {{game: {{expansion: {expansion}, grid_nodes: 5, "
                    f"theta_gain: implicit{extra}}}}}\n")
    return run_experiment(load_config(path))


def test_simulation_and_demonstration_problem_use_the_same_family(tmp_path):
    """grid on furniture: the robot's executed actions are its family at its belief mean (θ* in the
    complete model); the demonstration problem's dynamics and the belief update use that family
    (an action equal to the family's prediction of player 1 leaves the belief mean unchanged)."""
    res = grid_run(tmp_path, "grid")
    fam, sc = res.families[0], res.scenario
    rows = sc.control_slices()[1]
    for model in ("passive", "complete", "active"):
        run = res.runs[model]
        for t in (0, 7, 19):
            pred = fam(t, run.x[t], run.means[t, 0])
            assert np.allclose(run.u[t, rows], pred[rows], atol=1e-12)
    setup = prepare(res.config, "test")
    system, params = setup.system, setup.params
    assert np.array_equal(setup.families[0].flat(), fam.flat())
    run = res.runs["passive"]
    z = np.concatenate([run.x[5], run.means[5, 0], run.covs[5, 0].ravel(), sc.theta_true])
    u1 = fam(5, run.x[5], run.means[5, 0])[sc.control_slices()[0]]
    z_next = np.asarray(system.problem.dynamics(z, u1, params[5])).ravel()
    u = np.concatenate([u1, fam(5, run.x[5], run.means[5, 0])[rows]])
    assert np.allclose(z_next[:sc.n], np.asarray(sc.dynamics_function()(run.x[5], u)).ravel(), atol=1e-12)
    assert abs(z_next[sc.n] - run.means[5, 0, 0]) < 1e-12         # zero innovation


def test_expansions_coincide_on_an_lq_game(tmp_path):
    """Lunar lander (LQ): the equilibrium is affine in θ, so every expansion gives the same runs."""
    runs = {e: grid_run(tmp_path, e, "lunar_lander", ", grid_range: [-2.0, 3.0]").runs
            for e in ("truth", "prior", "grid")}
    for e in ("prior", "grid"):
        for model, run in runs[e].items():
            assert np.allclose(run.x, runs["truth"][model].x, atol=1e-8)
            assert np.allclose(run.means, runs["truth"][model].means, atol=1e-8)


@pytest.mark.parametrize("extra, match", [
    ("expansion: grid", r"cfg.yaml: key 'solver.game.grid_range': player 'autopilot' keeps a point estimate"),
    ("expansion: grid, grid_nodes: 1", r"key 'solver.game.grid_nodes': must be in \[2, inf\)"),
    ("expansion: nearby", r"key 'solver.game.expansion': unknown value 'nearby'"),
    ("grid_range: [1.0, 0.0]", r"key 'solver.game.grid_range' must be \[lo, hi\]"),
])
def test_expansion_config_errors(tmp_path, extra, match):
    path = tmp_path / "cfg.yaml"
    path.write_text(f"scenario: lunar_lander\nsolver: {{game: {{{extra}}}}}\n")
    with pytest.raises(ConfigError, match=match):
        run_experiment(load_config(path), str(path))
