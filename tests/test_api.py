"""The public API: one solver convention and one result base for every solver."""

import dataclasses
import inspect

import numpy as np
import pytest

from intentdemo import SolverError
from intentdemo.game import game_problem
from intentdemo.scenario import load_scenario
from intentdemo.solvers.ilqgames import ILQGamesResult, solve_ilqgames
from intentdemo.solvers.ilqr import ILQRResult, solve_ilqr
from intentdemo.solvers.nlp import NLPResult, solve_nlp
from intentdemo.solvers.result import SolverResult

SOLVERS = [solve_ilqgames, solve_ilqr, solve_nlp]
BASE = ["X", "U", "cost", "converged", "status", "reason", "iterations", "time_s", "history"]


@pytest.mark.parametrize("solver", SOLVERS, ids=lambda f: f.__name__)
def test_every_solver_has_the_one_signature(solver):
    params = list(inspect.signature(solver).parameters.values())
    P, K = inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY
    empty = inspect.Parameter.empty
    assert [(p.name, p.kind, p.default) for p in params[:5]] == [
        ("problem", P, empty), ("x0", P, empty), ("params", K, None), ("init", K, None),
        ("options", K, None)]
    # anything beyond the convention is an optional keyword (iLQGames' linearization, the
    # NLP's from_step)
    assert all(p.kind == K and p.default is not empty for p in params[5:])


@pytest.mark.parametrize("result", [ILQGamesResult, ILQRResult, NLPResult], ids=lambda c: c.__name__)
def test_every_result_extends_the_one_base(result):
    assert issubclass(result, SolverResult)
    names = [f.name for f in dataclasses.fields(result)]
    assert names[:len(BASE)] == BASE
    assert [f.name for f in dataclasses.fields(SolverResult)] == BASE


def test_invalid_init_raises_naming_the_problem_and_not_converged_is_a_result():
    sc = load_scenario("lunar_lander")
    prob = game_problem(sc)
    x0 = np.concatenate([sc.x0, sc.theta_true])
    with pytest.raises(SolverError, match=r"lunar_lander_game: init must be"):
        solve_ilqgames(prob, x0, init=np.zeros(3))
    from intentdemo.solvers.ilqgames import ILQGamesOptions
    res = solve_ilqgames(prob, x0, options=ILQGamesOptions(max_iterations=1))
    assert not res.converged and res.status == "iteration limit" and "iteration limit" in res.reason
    with pytest.raises(SolverError, match="single-player"):
        solve_ilqr(prob, x0)
