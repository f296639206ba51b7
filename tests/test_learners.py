"""The ``learners:`` key (simulated learners differ from the demonstrator's model), the
active_oracle and active_inferred models, and the fit columns of sweeps."""

import numpy as np
import pytest

from intentdemo import ConfigError, ScenarioError
from intentdemo.experiment.config import ExperimentConfig, load_config
from intentdemo.experiment.pipeline import demonstrate, prepare, run_experiment, teaching_law
from intentdemo.studies.sweep import plan

MODELS = ["active", "active_oracle", "active_inferred", "passive"]


def h2(**over):
    base = {"models": MODELS, "fit.replan_at": 8, "plots": False}
    return load_config("h2_lunar_lander", base | over)


def test_learners_equal_to_the_model_change_nothing():
    plain = run_experiment(load_config("h2_lunar_lander", {"plots": False}))
    same = run_experiment(load_config("h2_lunar_lander", {"plots": False,
                                                          "learners": {"autopilot": {"step": 0.3}}}))
    for m in plain.runs:
        assert np.allclose(np.asarray(plain.runs[m].u), np.asarray(same.runs[m].u), atol=1e-12, rtol=0)
        assert np.allclose(plain.runs[m].means, same.runs[m].means, atol=1e-12, rtol=0)


def test_wrong_model_learners_follow_their_own_dynamics_and_the_demonstrator_tracks_its_model():
    res = run_experiment(h2(learners={"autopilot": {"step": 0.75, "initial": [4.0]}}))
    setup = prepare(res.config, "test")
    K = -np.asarray(setup.game.player_policy(setup.scenario, 0).P)[:, :, setup.scenario.n:]
    law1 = setup.game.player_policy(setup.scenario, 0)
    for model in ("active", "passive"):
        run = res.runs[model]
        x, u, th = np.asarray(run.x), np.asarray(run.u), run.means[:, 0]
        assert th[0, 0] == 4.0
        for t in range(setup.scenario.horizon):   # θ̂⁺ = θ̂ + 2α_true K_θᵀ(u¹ − π¹(x; θ̂))
            pred = law1(t, np.concatenate([x[t], th[t]]))
            assert np.allclose(th[t + 1], th[t] + 2 * 0.75 * K[t].T @ (u[t, :1] - pred), atol=1e-9)
    # the active demonstrator plays its law at the belief it tracks with its model (α = 0.3, θ̂₀ = 0)
    demo = demonstrate(setup, res.config, "test")
    run, z = res.runs["active"], setup.z0.copy()
    params = setup.params
    for t in range(setup.scenario.horizon):
        z[:4], z[-1] = np.asarray(run.x)[t], run.theta_true[t, 0]
        assert np.allclose(np.asarray(run.u)[t, :1], demo.policy(t, z), atol=1e-9)
        z = np.asarray(setup.system.observe(z, np.asarray(run.u)[t], params[t])).ravel()
    m = res.metrics
    cum = {k: m[k]["estimates"]["autopilot"]["cumulative_squared_error"] for k in m}
    assert cum["active_oracle"] < cum["active"]          # knowing the learner helps here
    assert res.fits["active_inferred.replan"]["truth"]["autopilot.step"]["error"] == pytest.approx(0, abs=1e-6)


def test_oracle_is_the_active_run_of_the_true_model_and_inferred_equals_it_after_the_replan():
    res = run_experiment(h2(learners={"autopilot": {"step": 0.75, "initial": [4.0]}}))
    truth = run_experiment(load_config("h2_lunar_lander", {
        "plots": False, "parameters.mle_step": 0.75, "parameters.theta_hat0": [4.0]}))
    assert np.allclose(np.asarray(res.runs["active_oracle"].u), np.asarray(truth.runs["active"].u),
                       atol=1e-10)
    # from t = K the re-planned law, applied at the fitted belief, is the oracle's law at the truth
    setup = prepare(truth.config, "test")
    oracle = teaching_law(setup, truth.config, demonstrate(setup, truth.config, "test"), "test")
    run, K = res.runs["active_inferred"], 8
    for t in range(K, setup.scenario.horizon):
        z = np.concatenate([np.asarray(run.x)[t], run.means[t, 0], run.theta_true[t]])
        assert np.allclose(np.asarray(run.u)[t, :1], oracle(t, z), atol=1e-6)
    assert not np.allclose(np.asarray(run.u)[:K, :1], np.asarray(res.runs["active_oracle"].u)[:K, :1])


def test_fit_models_validate_against_the_truth_with_noise():
    cfg = h2(learners={"autopilot": {"step": 0.45}}, models=["passive"],
             **{"fit.models": ["passive"], "noise.sigma": {"human": 0.1, "autopilot": 0.1}})
    res = run_experiment(cfg)
    rec = res.fits["passive"]
    assert rec["truth"]["autopilot.step"]["value"] == 0.45
    assert rec["truth"]["autopilot.initial[0]"]["value"] == 0.0
    assert rec["truth"]["autopilot.step"]["within_2std"] in (True, False)
    assert abs(rec["truth"]["autopilot.step"]["error"]) < 5 * rec["parameters"]["autopilot.step"]["std"]


@pytest.mark.parametrize("over,error,match", [
    ({"learners": {"human": {"step": 1}}}, ConfigError, r"key 'learners.human': not an uncertain player"),
    ({"learners": {"autopilot": {"prior_mean": [1]}}}, ConfigError, r"'learners.autopilot.prior_mean': the gradient_mle estimator has no parameter"),
    ({"learners": {"autopilot": {"initial": [1, 2]}}}, ConfigError, r"'learners.autopilot.initial': expected 1 finite numbers"),
    ({"learners": {"autopilot": {"step": -1}}}, ScenarioError, r"learners.autopilot'.*step α must be positive"),
    ({"fit.replan_at": 0}, ConfigError, r"'active_inferred' needs key 'fit.replan_at' in 1..59"),
    ({"fit.models": ["complete"], "models": ["passive", "complete"]}, ConfigError, r"'fit.models': in 'complete'"),
    ({"fit.models": ["active"], "models": ["passive"]}, ConfigError, r"'fit.models': 'active' is not one of"),
])
def test_bad_learner_settings_are_named_before_any_solve(over, error, match):
    with pytest.raises(error, match=match):
        prepare(h2(**over), "cfg.yaml")


def test_sweep_over_the_learners_true_step():
    cfg = load_config("h2_lunar_lander", {"sweep": {"grid": {"learners.autopilot.step": [0.15, 0.6]}}})
    points = plan(cfg, "cfg.yaml")
    assert [p.config["learners"] for p in points] == [{"autopilot": {"step": 0.15}},
                                                       {"autopilot": {"step": 0.6}}]
    with pytest.raises(ConfigError, match="key 'learners.autopilot': expected a mapping"):
        plan(load_config("h2_lunar_lander", {"sweep": {"grid": {"learners.autopilot": [1]}}}), "c")
    assert isinstance(ExperimentConfig().learners, dict)
