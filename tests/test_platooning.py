"""Three-vehicle platooning (paper H3): the scenario's numbers, seeded random starts, a local
feedback-Nash check of the converged iLQGames solution, and the H3 regret claim.

``python tests/test_platooning.py`` runs the paper's full sweep (θ* ∈ linspace(0.1, 0.9, 10),
10 seeded starts each) and prints the regret table; CI runs 3 θ* × 2 starts.
"""

import dataclasses
import sys
import time
from functools import lru_cache

import numpy as np
import pytest

from intentdemo import ScenarioError, load_scenario
from intentdemo.experiment.config import load_config
from intentdemo.experiment.pipeline import run_experiment
from intentdemo.games.equilibrium import game_problem, solve_game
from intentdemo.solvers.policy import AffinePolicy
from intentdemo.solvers.ilqr import ILQROptions, solve_ilqr
from intentdemo.solvers.nash_check import unilateral_gains, unilateral_problem

from conftest import REPO

CONFIG = REPO / "configs" / "h3_platooning.yaml"


def h3_regret(thetas, seeds, config=CONFIG) -> dict:
    """Regret of every player under active and passive, for each θ* and seeded start:
    {θ*: {"active": (len(seeds), N), "passive": (len(seeds), N)}} (rows follow ``seeds``)."""
    base = load_config(config)
    out = {}
    for theta in thetas:
        rows = {"active": [], "passive": []}
        for seed in seeds:
            params = dict(base.parameters, theta=[float(theta)], start_seed=int(seed))
            res = run_experiment(dataclasses.replace(base, parameters=params, plots=False),
                                 where=f"{config} (θ* = {theta:.4g}, start_seed = {seed})")
            for model in rows:
                rows[model].append(list(res.metrics[model]["regret"].values()))
        out[float(theta)] = {m: np.array(v) for m, v in rows.items()}
    return out


@lru_cache(maxsize=None)
def nominal():
    cfg = load_config(CONFIG)
    sc = load_scenario("platooning", cfg.parameters)
    return sc, solve_game(sc, options=dataclasses.replace(cfg.solver.game, tolerance=1e-10))


def test_numbers_and_priors():
    sc = load_scenario("platooning")
    assert sc.n == 12 and sc.d == 1 and sc.horizon == 40 and sc.dt == 0.1
    assert [p.name for p in sc.players] == ["human", "av2", "av3"]
    assert not sc.players[0].uncertain
    for p in sc.players[1:]:           # the authors' Σ2,0 = θ* typo is fixed: both priors N(1, 1)
        assert p.estimator.mean0.tolist() == [1.0] and p.estimator.cov0.tolist() == [[1.0]]
    np.testing.assert_allclose(sc.x0.reshape(3, 4)[:, :2], [[0, 1.5], [1, 0.5], [1, 0]])


def test_collision_penalty_has_the_declared_weight():
    """AV2's stage cost with its car on top of the human's: the penalty adds
    w·(1 + exp(−d₂₃²/r²)) and vanishes for w = 0."""
    x = np.array([0.3, 1.0, np.pi / 2, 1.5, 0.3, 1.0, np.pi / 2, 1.5, 0.3, 0.8, np.pi / 2, 1.5])
    u, theta = np.zeros(6), np.array([0.3])
    costs = [float(load_scenario("platooning", {"collision_weight": w}).cost_functions()[0](
        x, u, theta)[1]) for w in (0.0, 2.5)]
    assert costs[1] - costs[0] == pytest.approx(2.5 * (1 + np.exp(-0.2 ** 2 / 0.3 ** 2)), rel=1e-12)


def test_random_starts_are_reproducible_and_in_range():
    nominal_sc = load_scenario("platooning")
    a, b = (load_scenario("platooning", {"start_seed": 7}) for _ in range(2))
    c = load_scenario("platooning", {"start_seed": 8})
    np.testing.assert_array_equal(a.x0, b.x0)
    assert not np.allclose(a.x0, c.x0)
    offset = a.x0 - nominal_sc.x0
    assert np.all((offset >= -0.4) & (offset <= 0.0))
    for p in a.players[1:]:
        assert 0.9 <= p.estimator.mean0[0] <= 1.0 and p.estimator.cov0[0, 0] == 1.0
    assert a.players[1].estimator.mean0[0] != a.players[2].estimator.mean0[0]
    with pytest.raises(ScenarioError, match="av3_follows"):
        load_scenario("platooning", {"av3_follows": "av1"})


def test_converged_game_is_a_local_feedback_nash_equilibrium():
    """No player lowers its own cost by more than 1e-6 (relative) by re-optimising alone (iLQR
    against the others' fixed feedback laws, from the equilibrium and from zero controls); the
    check fails for detuned gains."""
    sc, game = nominal()
    assert game.result.converged
    problem, x0 = game_problem(sc), np.concatenate([sc.x0, sc.theta_true])
    gains = unilateral_gains(problem, game.policy, x0)
    assert all(g.converged for g in gains)
    assert max(g.relative_gain for g in gains) < 1e-6
    data = game.policy.flat()
    for g in gains:                    # cold start: the same local optimum, not a better one
        cold = solve_ilqr(unilateral_problem(problem, g.player), x0, params=data,
                          options=ILQROptions(tolerance=1e-14))     # init: zero controls
        assert cold.cost >= g.equilibrium_cost - 1e-6 * max(1.0, abs(g.equilibrium_cost))
    pol = game.policy
    detuned = AffinePolicy(pol.x_ref, pol.u_ref, pol.P * 0.7)
    assert max(g.relative_gain for g in unilateral_gains(problem, detuned, x0)) > 1e-4


def test_h3_player1_regret_active_below_passive_small_sweep():
    table = h3_regret([0.1, 0.5, 0.9], seeds=[0, 1])
    for theta, rows in table.items():
        assert rows["active"][:, 0].mean() < rows["passive"][:, 0].mean(), theta


def main(n_theta: int = 10, n_seeds: int = 10) -> int:
    """The paper's sweep: print mean ± std regret per player and model, and the H3 verdict."""
    t0 = time.perf_counter()
    table = h3_regret(np.linspace(0.1, 0.9, n_theta), range(n_seeds))
    names = [p.name for p in load_scenario("platooning").players]
    print(f"{'θ*':>7} {'model':<8}" + "".join(f"{'regret ' + n:>22}" for n in names))
    ok = True
    for theta, rows in table.items():
        for model, r in rows.items():
            print(f"{theta:7.4f} {model:<8}" + "".join(
                f"{r[:, i].mean():>12.4f} ± {r[:, i].std():<7.4f}" for i in range(len(names))))
        ok &= rows["active"][:, 0].mean() < rows["passive"][:, 0].mean()
    print(f"H3 (player 1 mean regret active < passive at every θ*): {ok}; "
          f"{len(table) * n_seeds} runs in {time.perf_counter() - t0:.1f} s")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(*map(int, sys.argv[1:])))
