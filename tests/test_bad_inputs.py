"""The corpus of bad inputs and faults: every case exits with the documented code, one message
naming the file and the key (or the path), no traceback, and nothing that looks like a result.

Config and scenario files run in-process through ``main([...])``; faults (signals, killed
processes, lost Dask schedulers and workers) run with real processes in tests/test_faults.py.
"""

import re

import pytest

from intentdemo.cli import main
from intentdemo.experiment.config import RANGES, load_config, reference_rows

from conftest import TINY_GAME

LANDER = "scenario: lunar_lander\nplots: false\n"

# -- config files: (config text, words of the message); every one exits 2 before any solve -------
CONFIG_CASES = {
    "not UTF-8": (b"scenario: lunar_lander\nrho1: caf\xe9\n", ["line 2", "not UTF-8"]),
    "duplicate key": (LANDER + "rho2: 1\nrho2: 2\n", ["'rho2' is given twice", "lines 3 and 4"]),
    "duplicate nested key": (LANDER + "solver:\n  game:\n    tolerance: 1.0e-6\n    tolerance: 1.0e-3\n",
                             ["'tolerance' is given twice", "lines 5 and 6"]),
    "inf rho2": (LANDER + "rho2: .inf\n", ["key 'rho2'", "[0, inf)", "inf"]),
    "nan rho1": (LANDER + "rho1: .nan\n", ["key 'rho1'", "nan"]),
    "negative rho2": (LANDER + "rho2: -1\n", ["key 'rho2'", "[0, inf)"]),
    "inf noise sigma": (LANDER + "noise: {sigma: {autopilot: .inf}}\n", ["key 'noise.sigma.autopilot'"]),
    "negative noise sigma": (LANDER + "noise: {sigma: {autopilot: -0.1}}\n", ["key 'noise.sigma.autopilot'"]),
    "negative noise seed": (LANDER + "noise: {seed: -1}\n", ["key 'noise.seed'", "[0, inf)"]),
    "inf theta*": (LANDER + "theta_schedule: [{t: 0, theta: [.inf]}]\n", ["key 'theta_schedule[0].theta[0]'"]),
    "unsorted schedule": (LANDER + "theta_schedule: [{t: 20, theta: [50]}, {t: 0, theta: [25]}]\n",
                          ["key 'theta_schedule[1].t'", "increasing t"]),
    "duplicate schedule t": (LANDER + "theta_schedule: [{t: 5, theta: [1]}, {t: 5, theta: [2]}]\n",
                             ["key 'theta_schedule[1].t'", "each t once"]),
    "schedule beyond horizon": (LANDER + "theta_schedule: [{t: 99, theta: [1]}]\n", ["theta_schedule[0]", "horizon"]),
    "step factor 1.5": (LANDER + "solver: {game: {step_decrease: 1.5}}\n", ["key 'solver.game.step_decrease'", "(0, 1)"]),
    "step factor 0": (LANDER + "solver: {game: {initial_step: 0}}\n", ["key 'solver.game.initial_step'", "(0, 1]"]),
    "iteration limit 0": (LANDER + "solver: {game: {max_iterations: 0}}\n", ["key 'solver.game.max_iterations'", "[1, inf)"]),
    "negative tolerance": (LANDER + "solver: {demonstration: {tolerance: -1.0e-9}}\n",
                           ["key 'solver.demonstration.tolerance'", "(0, inf)"]),
    "inf regularization": (LANDER + "solver: {demonstration: {regularization: .inf}}\n",
                           ["key 'solver.demonstration.regularization'"]),
    "Ipopt print level": (LANDER + "solver: {nlp: {print_level: 99}}\n", ["key 'solver.nlp.print_level'", "[0, 12]"]),
    "Ipopt tolerance": (LANDER + "solver: {nlp: {tolerance: -1}}\n", ["key 'solver.nlp.tolerance'"]),
    "Ipopt bound push": (LANDER + "solver: {nlp: {warm_bound_push: 0.9}}\n", ["key 'solver.nlp.warm_bound_push'"]),
    "Ipopt unknown option": (LANDER + "solver: {nlp: {mu_strategy: adaptive}}\n", ["unknown key 'solver.nlp.mu_strategy'"]),
    "iterations as float": (LANDER + "solver: {game: {max_iterations: 2.5}}\n", ["key 'solver.game.max_iterations'", "integer"]),
    "convergence fraction": (LANDER + "metrics: {convergence_fraction: 1.5}\n", ["key 'metrics.convergence_fraction'"]),
    "block as scalar": (LANDER + "solver: 3\n", ["key 'solver'", "mapping"]),
    "string for a number": (LANDER + "rho2: fast\n", ["key 'rho2'", "number"]),
    "bool for a number": (LANDER + "rho2: true\n", ["key 'rho2'", "number"]),
    "models twice": (LANDER + "models: [active, active]\n", ["key 'models'", "twice"]),
    "unknown model": (LANDER + "models: [active, clever]\n", ["key 'models'", "clever"]),
    "unknown key": (LANDER + "rho3: 1\n", ["unknown key 'rho3'"]),
    "list at top level": ("- scenario: lunar_lander\n", ["top level must be a mapping"]),
    "YAML syntax": ("scenario: [lunar_lander\n", ["not valid YAML", "line"]),
    "empty file": ("", ["key 'scenario' is required"]),
    "sweep config run": (LANDER + "sweep: {grid: {rho2: [1, 2]}}\n", ["intentdemo sweep"]),
    # scenario parameters: checked against the type of the scenario's default
    "parameter string for number": (LANDER + "parameters: {horizon: '5'}\n", ["key 'parameters.horizon'", "a number"]),
    "parameter string in list": (LANDER + "parameters: {x0: [0, a, 0, 0]}\n", ["key 'parameters.x0[1]'", "a number"]),
    "parameter wrong length": (LANDER + "parameters: {x0: [0, 1]}\n", ["key 'parameters.x0'", "4 entries"]),
    "parameter bool for number": (LANDER + "parameters: {gravity: true}\n", ["key 'parameters.gravity'"]),
    "parameter number for bool": ("scenario: furniture\nparameters: {authors_angle_sign: 1}\n",
                                  ["key 'parameters.authors_angle_sign'", "true/false"]),
    "parameter number for string": ("scenario: platooning\nparameters: {av3_follows: 3}\n",
                                    ["key 'parameters.av3_follows'", "a string"]),
    "parameter not integer": (LANDER + "parameters: {horizon: 2.5}\n", ["key 'parameters.horizon'", "integer"]),
    "parameter inf": (LANDER + "parameters: {gravity: .inf}\n", ["key 'parameters.gravity'", "finite"]),
    "parameter unknown": (LANDER + "parameters: {gravty: 1}\n", ["key 'parameters.gravty'", "unknown"]),
    # scenario-level checks name the config file, the parameters.<key> and the scenario file line
    "horizon 0": (LANDER + "parameters: {horizon: 0}\n", ["key 'parameters.horizon'", "lunar_lander.py, line",
                                                          "horizon must be a positive integer"]),
    "dt negative": (LANDER + "parameters: {dt: -0.1}\n", ["key 'parameters.dt'", "dt must be a positive"]),
    "prior not PSD": ("scenario: furniture\nparameters: {prior_variance: -1.0}\n",
                      ["key 'parameters.prior_variance'", "furniture.py, line", "positive definite"]),
    "MLE step negative": (LANDER + "parameters: {mle_step: -1.0}\n", ["key 'parameters.mle_step'", "step"]),
    "unknown scenario": ("scenario: moon_base\n", ["key 'scenario'", "unknown scenario 'moon_base'"]),
    # resources: the memory estimate is checked before anything is built
    "horizon 1e7": (LANDER + "parameters: {horizon: 1e7}\n", ["about 258 GiB", "T = 10000000",
                                                                "key 'resources.max_memory_gib' = 4"]),
    "memory limit": (LANDER + "parameters: {horizon: 5000}\nresources: {max_memory_gib: 0.01}\n",
                     ["T = 5000", "key 'resources.max_memory_gib' = 0.01"]),
    "memory limit zero": (LANDER + "resources: {max_memory_gib: 0}\n", ["key 'resources.max_memory_gib'", "(0, inf]"]),
    "scenario not a file": ("scenario: nowhere/none.py\n", ["key 'scenario'", "none.py"]),
}

# -- scenario files: (source of scn.py, words); the config is "scenario: scn.py" ----------------
GOOD_BUILD = """
def build(p):
    sc = ScenarioBuilder("s", dt=0.1, horizon=p["horizon"])
""" + TINY_GAME
HEAD = "from intentdemo import GradientMLE, ScenarioBuilder\nPARAMETERS = {'horizon': 5}\n"
SCENARIO_CASES = {
    "syntax error": (HEAD + "def build(p)\n    return 1\n", ["scn.py, line 3", "SyntaxError"]),
    "raises in build": (HEAD + "def build(p):\n    x = 1\n    raise ValueError('my own mistake')\n",
                        ["scn.py, line 5", "ValueError: my own mistake"]),
    "raises at import": (HEAD + "1 / 0\n" + GOOD_BUILD, ["scn.py, line 3", "ZeroDivisionError"]),
    "missing module": ("import no_such_module_xyz\n" + HEAD + GOOD_BUILD,
                       ["scn.py, line 1", "No module named 'no_such_module_xyz'"]),
    "PARAMETERS a list": ("from intentdemo import GradientMLE, ScenarioBuilder\nPARAMETERS = [5]\n" + GOOD_BUILD,
                          ["scn.py", "'PARAMETERS' must be a mapping"]),
    "no build": (HEAD, ["scn.py", "'build' must be a function"]),
    "build returns None": (HEAD + "def build(p):\n    return None\n", ["scn.py", "not a Scenario"]),
    "builder misuse": (HEAD + GOOD_BUILD.replace("[x + a + b]", "[x + a * th]"),
                       ["scn.py, line 10", "dynamics may not depend on θ"]),
    "build exits": (HEAD + "import sys\ndef build(p):\n    sys.exit(3)\n", ["scn.py, line 5", "SystemExit"]),
    "bad parameter of own file": (HEAD + GOOD_BUILD.replace('p["horizon"]', 'p["horizon"] * "x"'),
                                  ["scn.py, line 5", "ValueError: invalid literal"]),
}

# -- sweeps: every point is validated (config, scenario checks, θ* schedule) before any runs ------
SWEEP = "scenario: lunar_lander\nplots: false\nmodels: [passive]\n"
SWEEP_CASES = {
    "point horizon too short for schedule": (SWEEP + "theta_schedule: [{t: 10, theta: [1]}]\n"
                                             "sweep: {grid: {parameters.horizon: [30, 5]}}\n",
                                             ["sweep point 1", "theta_schedule[0]", "horizon"]),
    "point scenario check": (SWEEP + "sweep: {grid: {parameters.dt: [0.1, -1.0]}}\n",
                             ["sweep point 1", "key 'parameters.dt'", "dt must be a positive"]),
    "point solver range": (SWEEP + "sweep: {grid: {solver.game.step_decrease: [0.5, 2]}}\n",
                           ["sweep point 1", "key 'solver.game.step_decrease'"]),
    "point negative seed": (SWEEP + "sweep: {grid: {noise.seed: [0, -1]}}\n", ["sweep point 1", "key 'noise.seed'"]),
    "point string parameter": (SWEEP + "sweep: {grid: {parameters.gravity: [1.0, heavy]}}\n",
                               ["sweep point 1", "key 'parameters.gravity'"]),
    "point inf ratio": (SWEEP + "sweep: {grid: {ratio: [1, .inf]}}\n", ["sweep point 1", "key 'rho2'"]),
    "point too large": (SWEEP + "sweep: {grid: {parameters.horizon: [10, 1e7]}}\n",
                        ["sweep point 1", "T = 10000000", "resources.max_memory_gib"]),
    "negative samples": (SWEEP + "sweep: {samples: -1, uniform: {rho2: [0, 1]}}\n", ["key 'sweep.samples'"]),
}


def check(capsys, argv, code, words, out=None):
    """``main(argv)`` exits with ``code``, prints ``words`` on stderr and no traceback, and
    leaves no result in ``out``."""
    assert main(argv) == code
    captured = capsys.readouterr()
    err = captured.err
    assert "Traceback" not in err + captured.out
    for w in words:
        assert w in err, f"{w!r} not in {err!r}"
    if out is not None:
        assert not any(out.rglob("results.json")) and not any(out.rglob("*.png"))
        assert not any(out.rglob("points/*.json"))
    return err


def _write(path, content):
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    return path


@pytest.mark.parametrize("case", CONFIG_CASES)
def test_bad_config(tmp_path, capsys, case):
    text, words = CONFIG_CASES[case]
    cfg = _write(tmp_path / "cfg.yaml", text)
    check(capsys, ["run", str(cfg), "--out", str(tmp_path / "out")], 2, [str(cfg)] + words, tmp_path)


@pytest.mark.parametrize("case", SCENARIO_CASES)
def test_bad_scenario_file(tmp_path, capsys, case):
    source, words = SCENARIO_CASES[case]
    _write(tmp_path / "scn.py", source)
    cfg = _write(tmp_path / "cfg.yaml", "scenario: scn.py\nplots: false\n")
    err = check(capsys, ["run", str(cfg), "--out", str(tmp_path / "out")], 2, [str(cfg)] + words, tmp_path)
    assert "intentdemo/" not in err.replace(str(cfg), "")        # no library frames


@pytest.mark.parametrize("case", SWEEP_CASES)
def test_bad_sweep_point_stops_before_any_point_runs(tmp_path, capsys, case):
    text, words = SWEEP_CASES[case]
    cfg = _write(tmp_path / "cfg.yaml", text)
    check(capsys, ["sweep", str(cfg), "--out", str(tmp_path / "out"), "--workers", "1"], 2,
          [str(cfg)] + words, tmp_path)


def test_compare_counts_the_nlp_in_its_memory_estimate(tmp_path, capsys):
    cfg = _write(tmp_path / "cfg.yaml", LANDER + "parameters: {horizon: 200000}\n")
    check(capsys, ["compare", str(cfg), "--out", str(tmp_path / "out")], 2,
          [str(cfg), "T = 200000", "NLP", "resources.max_memory_gib"], tmp_path)


def test_debug_shows_the_traceback_for_bug_reports(tmp_path, capsys):
    cfg = _write(tmp_path / "cfg.yaml", LANDER + "rho2: .inf\n")
    assert main(["run", str(cfg), "--debug", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "Traceback" in err and err.strip().endswith("[0, inf), got inf")


def test_exponent_numbers_are_numbers(tmp_path):
    """One rule: YAML 1.1 reads 1e3 as a string; intentdemo reads every exponent-form number as a
    number, and an integer key takes it when it is whole."""
    cfg = load_config(_write(tmp_path / "cfg.yaml", LANDER + "rho2: 4e0\nsolver: {game: {max_iterations: 1e3}}\n"
                                                              "parameters: {gravity: 1.62E+0}\n"))
    assert cfg.rho2 == 4.0 and cfg.solver.game.max_iterations == 1000 and cfg.parameters["gravity"] == 1.62
    assert load_config(_write(tmp_path / "t.yaml", "scenario: '1e3'\n")).scenario == "1e3"   # quoted: a string


def test_every_numeric_key_declares_its_range():
    numeric = {key for key, tp, _, _ in reference_rows() if re.match(r"(int|float|list\[float\]|dict\[str, float\])( |$)", tp)}
    assert numeric == set(RANGES)
