"""Learner inference: the fit recovers α and θ̂₀ from simulated play (exactly without noise,
within its ±2σ with noise), its Laplace std equals an independent finite-difference Hessian,
unidentifiable parameters are flagged, and bad observation files give clear errors."""

import json

import numpy as np
import pytest

from intentdemo import ConfigError
from intentdemo.experiment.config import ExperimentConfig
from intentdemo.experiment.pipeline import prepare, run_experiment
from intentdemo.inference.learner_fit import LearnerFit, Observations, fit, load_observations
from intentdemo.io.results import to_dict
from intentdemo.model.scenario import load_scenario

TRUE = {"mle_step": 0.45, "theta_hat0": [3.0]}      # the simulated autopilot; the model has 0.3, 0


def lander_run(sigma=0.0, seed=0, models=("passive",), **params):
    cfg = ExperimentConfig(scenario="lunar_lander", rho2=4.0, parameters=dict(TRUE, **params),
                           models=list(models), plots=False)
    cfg.noise.sigma, cfg.noise.seed = {"human": sigma, "autopilot": sigma}, seed
    return run_experiment(cfg)


MODEL = ExperimentConfig(scenario="lunar_lander", rho2=4.0, plots=False)


@pytest.mark.parametrize("model", ["passive", "active"])
def test_noise_free_run_recovers_alpha_and_initial_estimate(model):
    res = lander_run(models=(model,))
    f = fit(MODEL, res.runs[model])
    assert f.converged and f.diagnostics["identifiable"]
    assert abs(f.parameters["autopilot.step"]["value"] - 0.45) < 1e-6
    assert abs(f.parameters["autopilot.initial[0]"]["value"] - 3.0) < 1e-6
    # the fitted beliefs are the learner's recorded estimates
    assert np.allclose(f.beliefs[:, 0], res.runs[model].means[:, 0, 0], atol=1e-6)
    assert f.diagnostics["max_shooting_gap"] < 1e-9


def nll_by_simulation(res, alpha, theta0, sigma):
    """−log-likelihood of the autopilot's controls, computed with the ordinary belief system of
    a scenario built with (α, θ̂₀): independent of the fit's own model functions."""
    setup = prepare(ExperimentConfig(scenario="lunar_lander", parameters={
        "mle_step": alpha, "theta_hat0": [theta0]}), "test")
    run, system = res.runs["passive"], setup.system
    data, law = setup.game.policy.flat(), setup.game.player_policy(setup.scenario, 1)
    z = system.z0(x0=run.x[0])
    nll = 0.0
    for t in range(setup.scenario.horizon):
        z[:4] = run.x[t]
        r = run.u[t, 1:] - law(t, np.concatenate([run.x[t], z[4:5]]))
        nll += r @ r / (2 * sigma ** 2)
        z = np.asarray(system.observe(z, run.u[t], data[t])).ravel()
    return nll


def test_noisy_runs_within_two_sigma():
    """σ = 0.1 on both players' controls: the ±2σ intervals hold the truth in ≥ 8 of 10 seeds
    (P = 0.99 for calibrated 95 % intervals, 0.3 if the std were 2/3 of the true one)."""
    inside = np.zeros(2)
    for seed in range(10):
        f = fit(MODEL, lander_run(sigma=0.1, seed=seed).runs["passive"])
        assert f.converged and f.diagnostics["identifiable"]
        p = f.parameters
        for k, (name, truth) in enumerate((("autopilot.step", 0.45), ("autopilot.initial[0]", 3.0))):
            inside[k] += abs(p[name]["value"] - truth) <= 2 * p[name]["std"]
            assert 0 < p[name]["std"] < 0.2 * max(abs(truth), 1)
        assert 0.07 < f.sigma["autopilot"] < 0.13
    assert np.all(inside >= 8), inside


def test_laplace_std_is_the_inverse_fd_hessian_of_an_independent_likelihood():
    res = lander_run(sigma=0.1, seed=0)
    f = fit(MODEL, res.runs["passive"])
    p = f.parameters
    a, th, s = p["autopilot.step"]["value"], p["autopilot.initial[0]"]["value"], f.sigma["autopilot"]
    h = np.array([1e-4, 1e-3])
    x0 = np.array([a, th])

    def nll(v):
        return nll_by_simulation(res, v[0], v[1], s)

    H = np.zeros((2, 2))
    for i in range(2):
        for j in range(2):
            ei, ej = np.eye(2)[i] * h[i], np.eye(2)[j] * h[j]
            H[i, j] = (nll(x0 + ei + ej) - nll(x0 + ei - ej) - nll(x0 - ei + ej)
                       + nll(x0 - ei - ej)) / (4 * h[i] * h[j])
    N, p_free = 120, 2                    # σ estimated: variances × N/(N − p)
    assert f.diagnostics["dof_factor"] == N / (N - p_free)
    std_fd = np.sqrt(np.diag(np.linalg.inv(H)) * N / (N - p_free))
    assert np.allclose([p["autopilot.step"]["std"], p["autopilot.initial[0]"]["std"]], std_fd,
                       rtol=1e-3)
    # the optimum: the independent likelihood does not decrease in any direction
    assert nll(x0) <= min(nll(x0 + d) for d in (h * [1, 0], -h * [1, 0], h * [0, 1], -h * [0, 1]))
    assert np.isclose(f.log_likelihood, -nll(x0) - 120 * np.log(np.sqrt(2 * np.pi) * s), rtol=1e-9)


def test_unexcited_estimate_flags_alpha_as_unidentifiable():
    """θ* = θ̂₀ and no noise: player 1's actions never move the estimate, so α is not determined."""
    res = lander_run(theta=[3.0])
    f = fit(MODEL, res.runs["passive"])
    assert f.diagnostics["unidentifiable"] == ["autopilot.step"]
    assert f.parameters["autopilot.step"]["std"] is None
    assert f.diagnostics["hessian_rank"] == 1 and not f.diagnostics["identifiable"]
    assert abs(f.parameters["autopilot.initial[0]"]["value"] - 3.0) < 1e-6   # this one is
    assert f.parameters["autopilot.initial[0]"]["std"] is not None


def test_gaussian_belief_fit_and_covariance_scale_invariance():
    """Σ₀ and μ₀ of the furniture robot are recovered; Σ₀ together with R is not identifiable
    (scaling both leaves every belief mean unchanged) and is flagged."""
    truth = ExperimentConfig(scenario="furniture", models=["passive"], plots=False,
                             parameters={"prior_mean": [0.5], "prior_variance": 0.8})
    run = run_experiment(truth).runs["passive"]
    model = ExperimentConfig(scenario="furniture", plots=False)
    f = fit(model, run)
    assert f.converged
    assert abs(f.parameters["robot.prior_mean[0]"]["value"] - 0.5) < 1e-6
    assert abs(f.parameters["robot.prior_cov[0,0]"]["value"] - 0.8) < 1e-6
    both = fit(model, run, parameters=["robot.prior_cov", "noise_cov"], max_iterations=50)
    assert set(both.diagnostics["unidentifiable"]) >= {"robot.prior_cov[0,0]", "robot.noise_cov[0,0]"}
    assert all(both.parameters[n]["std"] is None for n in both.diagnostics["unidentifiable"])


# -- observation files -----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def results_json(tmp_path_factory):
    res = lander_run(models=("active", "passive", "complete"))
    path = tmp_path_factory.mktemp("obs") / "results.json"
    path.write_text(json.dumps(to_dict(res)))
    return path


def test_results_json_and_csv_give_the_same_fit(results_json, tmp_path):
    sc = load_scenario("lunar_lander")
    obs = load_observations(results_json, sc, "passive")
    run = json.loads(results_json.read_text())["models"]["passive"]
    rows = ["t,px,py,vx,vy,human.ax,autopilot.ax,autopilot.ay"]
    for t, x in enumerate(run["x"]):
        u = [run["u"]["human"][t][0], *run["u"]["autopilot"][t]] if t < len(run["u"]["human"]) else ["", "", ""]
        rows.append(",".join(str(v) for v in [t, *x, *u]))
    csv_path = tmp_path / "run.csv"
    csv_path.write_text("\n".join(rows) + "\n")
    obs_csv = load_observations(csv_path, sc)
    assert np.array_equal(obs.x, obs_csv.x) and np.array_equal(obs.u, obs_csv.u)
    f = fit(MODEL, csv_path)
    assert abs(f.parameters["autopilot.step"]["value"] - 0.45) < 1e-6


def test_compact_results_are_read_from_their_npz(tmp_path):
    res = lander_run()
    res.config.resources.compact_above_mib = 0.0
    res.save(tmp_path / "run")
    assert (tmp_path / "run" / "results.npz").is_file()
    f = fit(MODEL, tmp_path / "run" / "results.json", model="passive")
    assert abs(f.parameters["autopilot.step"]["value"] - 0.45) < 1e-6


def _edit(results_json, tmp_path, change):
    data = json.loads(results_json.read_text())
    change(data["models"]["passive"])
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    return path


@pytest.mark.parametrize("change,match", [
    (lambda r: r["u"].pop("autopilot"), r"no controls of player\(s\) autopilot"),
    (lambda r: r["u"]["autopilot"][5].pop(), r"'u.autopilot' has shape|rows of numbers"),
    (lambda r: r.__setitem__("x", [row[:3] for row in r["x"]]), r"'x' has shape \(61, 3\), expected rows of 4"),
    (lambda r: r["u"]["human"][7].__setitem__(0, None), r"'u.human' is not a finite number at step t = 7"),
    (lambda r: r["x"].__setitem__(slice(30, None), []), r"'x' has 30 rows; 60 steps"),
    (lambda r: r["u"].__setitem__("pilot", r["u"]["human"]), r"unknown player 'pilot'"),
])
def test_bad_observation_files_are_named(results_json, tmp_path, change, match):
    with pytest.raises(ConfigError, match=match):
        load_observations(_edit(results_json, tmp_path, change), load_scenario("lunar_lander"), "passive")


def test_bad_files_and_settings(results_json, tmp_path):
    sc = load_scenario("lunar_lander")
    with pytest.raises(ConfigError, match="uncertain players act on θ\\*"):
        load_observations(results_json, sc, "complete")
    with pytest.raises(ConfigError, match="no run of model 'noisy'"):
        load_observations(results_json, sc, "noisy")
    with pytest.raises(ConfigError, match="run is of scenario 'lunar_lander'"):
        load_observations(results_json, load_scenario("bimanual"), "passive")
    bad = tmp_path / "bad.csv"
    bad.write_text("px,py,vx,vy,human.ax,autopilot.ax,autopilot.ay\n0,30,0,0,1,2,x\n")
    with pytest.raises(ConfigError, match="column 'autopilot.ay', row 2: 'x' is not a number"):
        load_observations(bad, sc)
    bad.write_text("px,py,vx,vy,human.ax\n0,30,0,0,1\n")
    with pytest.raises(ConfigError, match="no control columns of player 'autopilot'"):
        load_observations(bad, sc)
    bad.write_text("px,py,vx,vy,human.ax,autopilot.ax,autopilot.ay\n0,30,0,0,1,2,\n0,30,0,0,1,2,3\n")
    with pytest.raises(ConfigError, match="column 'autopilot.ay' is empty or not finite at step t = 0"):
        load_observations(bad, sc)
    with pytest.raises(ConfigError, match="'fit.parameters': 'autopilot.prior_cov': no such"):
        fit(MODEL, results_json, model="passive", parameters=["autopilot.prior_cov"])
    with pytest.raises(ConfigError, match="'human' is not an uncertain player"):
        fit(MODEL, results_json, model="passive", parameters=["human.step"])
    with pytest.raises(ConfigError, match="'fit.steps' = 70, but the observations have 60"):
        fit(MODEL, results_json, model="passive", steps=70)
    obs = Observations(np.zeros((5, 3)), np.zeros((5, 3)))
    setup = prepare(MODEL, "test")
    with pytest.raises(ConfigError, match="do not fit the scenario"):
        LearnerFit(setup.system, setup.params, obs)


def test_cli_fit_writes_fit_json_and_figure(results_json, tmp_path):
    from intentdemo.cli import main
    out = tmp_path / "fit"
    assert main(["fit", "h2_lunar_lander", "--observations", str(results_json), "--model", "passive",
                 "--out", str(out)]) == 0
    data = json.loads((out / "fit.json").read_text())
    assert set(data) == {"parameters", "sigma", "log_likelihood", "converged", "iterations", "time_s",
                         "diagnostics", "provenance"}
    assert set(data["parameters"]["autopilot.step"]) == {"value", "std"}
    assert abs(data["parameters"]["autopilot.step"]["value"] - 0.45) < 1e-6 and data["converged"]
    assert (out / "fit.png").stat().st_size > 10_000
    assert main(["fit", "h2_lunar_lander", "--observations", str(tmp_path / "missing.json"),
                 "--out", str(out)]) == 2
