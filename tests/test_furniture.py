"""Furniture moving (paper H4): rigid-rod kinematics, and for θ* ∈ {0.3, 1.1} with ρ2 = 0 the
human's task cost and the table-angle error are lower under active than under passive."""

import dataclasses
from functools import lru_cache

import numpy as np
import pytest

from intentdemo import load_scenario
from intentdemo.experiment.config import load_config
from intentdemo.experiment.pipeline import run_experiment

from conftest import REPO


@lru_cache(maxsize=None)
def result(theta: str):
    cfg = load_config(REPO / "configs" / f"h4_furniture_theta_{theta}.yaml")
    return run_experiment(dataclasses.replace(cfg, plots=False))


def angle_rate(sc, x, u, h=1e-7):
    """ψ̇ of the scenario's discrete map, by a forward difference over a tiny ΔT."""
    return (np.asarray(sc.dynamics_function()(x, u)).ravel()[2] - x[2]) / h


@pytest.mark.parametrize("authors", [False, True])
def test_angle_rate_is_the_rigid_rod(authors):
    """Move both handles by their velocities for a tiny time: the rod's angle atan2(p^H − p^R)
    changes at the scenario's rate (the authors' sign flips the cos term, so it does not)."""
    rng = np.random.default_rng(1)
    sc = load_scenario("furniture", {"dt": 1e-7, "authors_angle_sign": authors})
    L = sc.parameters["rod_length"]
    for _ in range(5):
        x, u = rng.normal(size=3), rng.normal(size=4)          # u = (u^H, u^R)
        uh, ur = u[:2], u[2:]
        pr = x[:2]
        ph = pr + L * np.array([np.cos(x[2]), np.sin(x[2])])
        h = 1e-7
        d = (ph + h * uh) - (pr + h * ur)
        rod = (np.arctan2(d[1], d[0]) - x[2] + np.pi) % (2 * np.pi) - np.pi
        rigid = rod / h
        if authors:
            flip = 2 * (uh[1] - ur[1]) * np.cos(x[2]) / L      # twice the cos term
            assert angle_rate(sc, x, u) == pytest.approx(rigid - flip, rel=1e-5, abs=1e-5)
        else:
            assert angle_rate(sc, x, u) == pytest.approx(rigid, rel=1e-5, abs=1e-5)


def test_authors_sign_is_the_mirrored_rigid_rod():
    """The authors' angle rate is the rigid rod with ψ measured clockwise (y → −y): their run from
    (2, −2) equals the rigid rod's from (2, +2), y-components mirrored, in every model and for
    both θ* — states, controls, belief μ and Σ, costs (the H4 configs use the latter)."""
    for theta in ("0.3", "1.1"):
        cfg = load_config(REPO / "configs" / f"h4_furniture_theta_{theta}.yaml")
        assert cfg.parameters["x0"] == [2.0, 2.0, 0.6]
        authors = run_experiment(dataclasses.replace(
            cfg, plots=False, parameters={**cfg.parameters, "x0": [2.0, -2.0, 0.6], "authors_angle_sign": True}))
        rigid = result(theta)
        for model, a in authors.runs.items():
            b = rigid.runs[model]
            assert np.max(np.abs(a.x - b.x * [1, -1, 1])) < 1e-12
            assert np.max(np.abs(a.u - b.u * [1, -1, 1, -1])) < 1e-12     # (u^H, u^R), y mirrored
            assert np.max(np.abs(a.means - b.means)) < 1e-12
            assert (a.covs is None and b.covs is None) or np.max(np.abs(a.covs - b.covs)) < 1e-12
            assert np.max(np.abs(a.stage_cost - b.stage_cost)) < 1e-12
        # and it is not a coincidence of the test: the rigid rod from (2, −2) is another run
        other = run_experiment(dataclasses.replace(
            cfg, plots=False, parameters={**cfg.parameters, "x0": [2.0, -2.0, 0.6]}))
        assert np.max(np.abs(other.runs["active"].means - rigid.runs["active"].means)) > 1e-3


def test_paper_numbers():
    sc = load_scenario("furniture")
    assert sc.n == 3 and sc.horizon == 20 and sc.dt == 0.1 and sc.x0[2] == 0.6
    robot = sc.players[1]
    assert [p.name for p in sc.players] == ["human", "robot"] and robot.uncertain
    assert robot.estimator.mean0.tolist() == [0.1] and robot.estimator.cov0.tolist() == [[0.4]]
    cfg = load_config(REPO / "configs" / "h4_furniture_theta_0.3.yaml")
    assert cfg.parameters["theta"] == [0.3] and cfg.rho1 == 1.0 and cfg.rho2 == 0.0


@pytest.mark.parametrize("theta", ["0.3", "1.1"])
def test_h4_active_lowers_task_cost_and_angle_error(theta):
    res = result(theta)
    assert res.game.result.converged and res.demonstration.converged
    cost = {m: r.total_cost[0] for m, r in res.runs.items()}
    assert cost["active"] < cost["passive"]
    target = float(theta)
    err = {m: np.abs(r.x[:, 2] - target) for m, r in res.runs.items()}
    assert np.sum(err["active"] ** 2) < np.sum(err["passive"] ** 2)


def test_h4_angle_closer_to_target_at_every_step_for_1_1():
    """θ* = 1.1 (far from ψ₀ = 0.6): the angle is closer to θ* under active at every t ≥ 1.
    (For θ* = 0.3 passive crosses θ* earlier and overshoots further; see the report.)"""
    runs = result("1.1").runs
    a, p = (np.abs(runs[m].x[1:, 2] - 1.1) for m in ("active", "passive"))
    assert np.all(a < p)
