"""Beyond the first-order belief model (solver.game.theta_gain, solver.game.expansion).

θ-gains: the implicit derivative of the iLQGames fixed point equals central differences of
re-solves on the nonlinear games, while −P_θ does not; on LQ games all three methods agree.
"""

import numpy as np
import pytest

from intentdemo import ConfigError, load_scenario
from intentdemo.config import load_config
from intentdemo.game import GameOptions, solve_game

from test_ilqgames import toy_game

TIGHT = dict(tolerance=1e-12, max_iterations=2000)


def gains(sc, **options):
    opt = GameOptions(**{**TIGHT, **options})
    return {m: solve_game(sc, options=opt, theta_gain_method=m) for m in ("lq", "implicit", "fd")}


def rel(a, b):
    return np.max(np.abs(a - b)) / np.max(np.abs(b))


@pytest.mark.parametrize("name, options", [("furniture", {}), ("platooning", {"initial_step": 0.5})])
def test_implicit_theta_gain_is_the_derivative_of_the_equilibrium(name, options):
    """implicit = fd to 1e-6 relative; −P_θ is off by more than 1 % (the first-order model)."""
    sol = gains(load_scenario(name), **options)
    K = {m: s.gain.K for m, s in sol.items()}
    assert K["implicit"].shape == K["lq"].shape == (sol["lq"].result.U.shape[0],
                                                     sol["lq"].result.U.shape[1], 1)
    assert rel(K["implicit"], K["fd"]) < 1e-6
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
    assert np.max(np.abs(K["implicit"] - K["lq"])) <= 1e-10 * scale
    assert np.max(np.abs(K["fd"] - K["lq"])) <= 1e-10 * scale


def test_theta_gain_from_yaml_and_bad_values(tmp_path):
    path = tmp_path / "cfg.yaml"
    path.write_text("scenario: furniture\nsolver: {game: {theta_gain: implicit}}\n")
    assert load_config(path).solver.game.theta_gain == "implicit"
    path.write_text("scenario: furniture\nsolver: {game: {theta_gain: exact}}\n")
    with pytest.raises(ConfigError, match=r"cfg.yaml: key 'solver.game.theta_gain': unknown value 'exact'"):
        load_config(path)
    with pytest.raises(ConfigError, match="unknown theta_gain 'exact'"):
        solve_game(load_scenario("furniture"), theta_gain_method="exact")
