"""Mutation check: do the tests notice a wrong implementation?

Each mutation plants one plausible bug in the package (in a fresh Python process, by patching a
class before any test imports it) and runs the tests; a mutation no test fails on is reported as
MISSED and the script exits 1.

    python tests/mutations.py                       # the Proposition / lunar-lander tests
    python tests/mutations.py tests/               # any pytest arguments: here the whole suite

Mutations:

* ``game_gains``     — the game's feedback gains P × 0.9 (every player, every t; feed-forward kept);
* ``teaching_gains`` — the teaching law's feedback gains × 0.9 (iLQR's law π̄¹; its plan kept);
* ``estimator_step`` — the gradient-MLE update uses 1.1 α (the declared α unchanged);
* ``terminal_demo``  — the demonstration cost's terminal term ρ2 Σⱼ‖θ̂ʲ_T − θ*‖² dropped.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

DEFAULT_TESTS = ["tests/test_lunar_lander.py"]
MARK = "MUTATION-RESULT "


def _scale_gains(cls, factor: float) -> None:
    """After cls.__init__, scale self.policy.P (the object is shared, so every user sees it)."""
    init = cls.__init__

    def mutated(self, *args, **kwargs):
        init(self, *args, **kwargs)
        self.policy.P = factor * self.policy.P
    cls.__init__ = mutated


def game_gains():
    from intentdemo.games.equilibrium import GameSolution
    _scale_gains(GameSolution, 0.9)


def teaching_gains():
    from intentdemo.solvers.ilqr import ILQRResult
    _scale_gains(ILQRResult, 0.9)


def estimator_step():
    import casadi as ca

    from intentdemo.model.estimators import GradientMLE

    def update(self, b, u1, predict, d):
        return b - 1.1 * self.step * ca.gradient(ca.sumsqr(u1 - predict(b)), b)
    GradientMLE.update = update


def terminal_demo():
    from intentdemo.games.belief_system import BeliefSystem
    init = BeliefSystem.__init__

    def mutated(self, *args, **kwargs):
        init(self, *args, **kwargs)
        _, c_T = self.scenario.cost_functions()
        self.terminal_cost = self.rho1 * c_T(self.x, self.theta_star)[0]
    BeliefSystem.__init__ = mutated


MUTATIONS = {f.__name__: f for f in (game_gains, teaching_gains, estimator_step, terminal_demo)}


def _child(name: str, pytest_args: list[str]) -> None:
    import pytest

    failed = []

    class Collect:
        def pytest_runtest_logreport(self, report):
            if report.failed:
                failed.append(report.nodeid)

    if name != "none":
        MUTATIONS[name]()
    code = pytest.main([*pytest_args, "-q", "-p", "no:cacheprovider", "--no-header", "-p", "no:warnings"],
                       plugins=[Collect()])
    print(MARK + json.dumps({"failed": sorted(set(failed)), "exit": int(code)}))


def run(name: str, pytest_args: list[str]) -> dict:
    repo = Path(__file__).resolve().parent.parent
    proc = subprocess.run([sys.executable, __file__, "--apply", name, "--", *pytest_args],
                          cwd=repo, capture_output=True, text=True)
    for line in proc.stdout.splitlines():
        if line.startswith(MARK):
            return json.loads(line[len(MARK):])
    raise RuntimeError(f"mutation {name}: the test run produced no result\n{proc.stdout[-2000:]}"
                       f"\n{proc.stderr[-2000:]}")


def main(argv: list[str]) -> int:
    if argv[:1] == ["--apply"]:
        _child(argv[1], argv[3:])
        return 0
    args = argv or DEFAULT_TESTS
    base = run("none", args)
    print(f"tests: {' '.join(args)}")
    print(f"unmutated: {len(base['failed'])} failing" + (f": {base['failed']}" if base["failed"] else ""))
    if base["failed"] or base["exit"] not in (0,):
        print("the unmutated package must pass first")
        return 1
    missed = []
    for name in MUTATIONS:
        res = run(name, args)
        caught = res["failed"]
        print(f"{name:<15} {'caught by ' + str(len(caught)) if caught else 'MISSED'}"
              + "".join(f"\n    {t}" for t in caught))
        if not caught:
            missed.append(name)
    print("every mutation caught" if not missed else f"missed: {', '.join(missed)}")
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
