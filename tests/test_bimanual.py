"""Bi-manual pot lifting (H1): LQ exactness, the estimate dynamics, H1 with and without noise."""

import numpy as np
import pytest

from intentdemo.games.belief_system import BeliefSystem
from intentdemo.experiment.config import load_config
from intentdemo.games.equilibrium import game_problem, solve_game
from intentdemo.model.scenario import load_scenario
from intentdemo.experiment.simulate import simulate
from intentdemo.solvers.ilqr import solve_ilqr
from intentdemo.solvers.nash_check import unilateral_gains

from conftest import REPO

RATIOS = load_config(REPO / "configs" / "h1_bimanual_ratio_sweep.yaml").sweep.grid["ratio"]
FRACTION = 0.1


def steps_to_fraction(err, fraction=FRACTION):
    """First t with err_t ≤ fraction·err_0 (independent of intentdemo.metrics)."""
    hits = np.flatnonzero(err <= fraction * err[0])
    return int(hits[0]) if hits.size else len(err)


@pytest.fixture(scope="module")
def bimanual():
    sc = load_scenario("bimanual")
    return sc, solve_game(sc)


def test_lq_game_is_exact_and_a_feedback_nash_equilibrium(bimanual):
    sc, game = bimanual
    assert game.result.converged and game.result.iterations <= 2          # one Riccati pass
    x0 = np.concatenate([sc.x0, sc.theta_true])
    gains = unilateral_gains(game_problem(sc), game.policy, x0)
    assert all(g.converged and abs(g.relative_gain) < 1e-9 for g in gains)
    # exact for every θ: the law solved at θ* reproduces the game solved at another θ
    other = solve_game(sc, theta=[0.1])
    z = np.array([-0.2, 0.05, 0.3, -0.1, 0.1])
    for t in (0, 11, sc.horizon - 1):
        assert np.allclose(game.policy(t, z), other.policy(t, z), atol=1e-10)


def test_right_arm_goes_to_the_opposite_handle_and_passive_estimate_contracts(bimanual):
    sc, game = bimanual
    system = BeliefSystem(sc, 1.0, 0.0)
    theta = np.tile(sc.theta_true, (sc.horizon + 1, 1))
    complete = simulate("complete", system, game.policy, theta)
    h = -sc.theta_true[0]
    assert abs(complete.x[-1, 1] - (-h)) < 0.03 and abs(complete.x[-1, 3] - h) < 0.03   # left low, right up
    passive = simulate("passive", system, game.policy, theta)
    # gradient-MLE with π¹ affine in θ: θ̂⁺ − θ* = (1 − 2α‖K_t‖²)(θ̂ − θ*) exactly (noise-free)
    K = game.theta_gain(sc, 0)[:, :, 0]                                   # (T, 2): ∂π¹_t/∂θ
    assert np.allclose(K[:, 0], 0, atol=1e-12) and np.all(K[:, 1] > 0)    # moves along y only
    alpha = sc.players[1].estimator.step
    factor = 1 - 2 * alpha * np.sum(K ** 2, axis=1)
    assert np.all(np.abs(factor) < 1)                                     # Proposition 1's condition
    err = passive.means[:, 0, 0] - sc.theta_true[0]
    assert np.allclose(err[1:], factor * err[:-1], rtol=1e-9, atol=1e-15)
    assert steps_to_fraction(np.abs(err)) == 10                           # as documented


@pytest.fixture(scope="module")
def solved(bimanual):
    """Per ratio: the belief system and player 1's exact LQR teaching law."""
    sc, game = bimanual
    out = {}
    for ratio in RATIOS:
        system = BeliefSystem(sc, 1.0, ratio)
        demo = solve_ilqr(system.problem, system.z0(), params=game.policy.flat())
        assert demo.converged and demo.iterations <= 2                  # exact LQR
        out[ratio] = (system, demo.policy)
    return out


def h1_numbers(bimanual, solved, sigma=0.0, seed=0):
    sc, game = bimanual
    theta = np.tile(sc.theta_true, (sc.horizon + 1, 1))
    noise = np.array([sigma, sigma])
    steps_active, deviation = [], []
    for ratio in RATIOS:
        system, teach = solved[ratio]
        runs = {m: simulate(m, system, game.policy, theta, teaching=teach, noise_sigma=noise,
                            rng=np.random.default_rng(seed)) for m in ("active", "passive")}
        err = {m: np.abs(r.means[:, 0, 0] - sc.theta_true[0]) for m, r in runs.items()}
        steps_active.append(steps_to_fraction(err["active"]))
        steps_passive = steps_to_fraction(err["passive"])
        deviation.append(np.max(np.linalg.norm(runs["active"].x[:, :2] - runs["passive"].x[:, :2], axis=1)))
    return np.array(steps_active), steps_passive, np.array(deviation), runs


def test_h1_faster_than_passive_monotone_in_the_ratio_and_exaggerating(bimanual, solved):
    sc, _ = bimanual
    steps, passive, dev, runs = h1_numbers(bimanual, solved)
    assert np.all(steps < passive)
    assert np.all(np.diff(steps) <= 0)
    assert np.all(np.diff(dev) > 0)
    # the exaggeration is *towards* the lower handle: the active left arm is lower than passive
    dy = runs["active"].x[:, 1] - runs["passive"].x[:, 1]
    assert dy[1:6].max() < 0


def test_h1_ordering_holds_in_the_mean_over_20_noise_seeds(bimanual, solved):
    sigma = load_config(REPO / "configs" / "h1_bimanual_noise.yaml").noise.sigma["left"]
    assert sigma > 0
    results = [h1_numbers(bimanual, solved, sigma, seed) for seed in range(20)]
    steps = np.mean([r[0] for r in results], axis=0)
    passive = np.mean([r[1] for r in results])
    dev = np.mean([r[2] for r in results], axis=0)
    assert np.all(steps < passive) and np.all(np.diff(steps) <= 0) and np.all(np.diff(dev) > 0)
    # the noise is real: seeds differ, and a seed reproduces its run exactly
    sc, game = bimanual
    a, b, c = (simulate("passive", solved[1][0], game.policy, np.tile(sc.theta_true, (sc.horizon + 1, 1)),
                        noise_sigma=np.array([sigma, sigma]), rng=np.random.default_rng(s)).x
               for s in (0, 1, 0))
    assert not np.allclose(a, b) and np.array_equal(a, c)
