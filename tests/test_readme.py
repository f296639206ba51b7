"""Every snippet of the README is kept true: the Python ones run, the shell commands run (or, for
what CI itself runs, are what .ci/run runs), the YAML config loads and runs. A new snippet that
no test here checks fails ``test_every_snippet_is_checked``."""

import re
import shlex
import subprocess
import sys

import numpy as np
import pytest

import intentdemo
from intentdemo.cli import main, parser
from intentdemo.io.catalog import shipped_configs
from intentdemo.studies.reproduce import CHECKS

from conftest import REPO

README = (REPO / "README.md").read_text()
CI = (REPO / ".ci" / "run").read_text()
#: (language, code) of every fenced block, in order
BLOCKS = re.findall(r"^```(\w*)\n(.*?)^```", README, re.S | re.M)


def blocks(language: str, containing: str = "") -> list[str]:
    return [code for lang, code in BLOCKS if lang == language and containing in code]


def commands() -> list[str]:
    """The shell commands of the README's bash blocks, one per line."""
    return [line for code in blocks("bash") for line in code.strip().splitlines()]


def run_cli(command: str) -> int:
    """An ``intentdemo …`` command line, run in the current folder."""
    return main(shlex.split(command)[1:])


def test_every_snippet_is_checked():
    """Each block is one of the kinds the tests below check, each shell line one of the commands
    they know: the Python API, a scenario file, a config, ``pip install … && X`` (X checked),
    ``intentdemo …`` (run), ``dask …`` (its options checked)."""
    for lang, code in BLOCKS:
        assert lang in ("python", "bash", "yaml"), f"README block of unchecked language {lang!r}"
    for line in commands():
        rest = line.split("&& ", 1)[1] if line.startswith("pip install") else line
        assert rest.startswith(("intentdemo ", "dask ", "python -m pytest", "python -m sphinx")), \
            f"README command no test checks: {line}"
    assert len(blocks("python")) == 3 and len(blocks("yaml")) == 1


def test_readme_opens_with_the_two_fresh_machine_commands(tmp_path, monkeypatch):
    """The first block: install and run H2, naming the shipped config by its name (true in a
    checkout and for a wheel user in any folder: CI runs it from the installed wheel outside the
    checkout, and here it runs too); install and test (CI runs the README's test command)."""
    first = blocks("bash")[0].strip().splitlines()
    assert len(first) == 2
    assert first[0].startswith("pip install -e . && intentdemo run ")
    assert first[1].startswith('pip install -e ".[test]" && ')
    run = first[0].split("&& ")[1]
    name = run.split("intentdemo run ")[1].split()[0]
    assert name in shipped_configs() and (REPO / "configs" / f"{name}.yaml").is_file()
    assert run in CI.split("# -- the installed wheel")[1]       # from the wheel, in an empty folder
    assert first[1].split("&& ")[1] in CI       # CI runs the README's test command
    monkeypatch.chdir(tmp_path)
    assert run_cli(run) == 0
    out = tmp_path / run.split("--out ")[1]
    assert (out / "results.json").is_file() and (out / "trajectory.png").is_file()


def test_the_documentation_command_is_what_ci_runs():
    """The "Documentation" section's build command: CI runs it (and then the browser check)."""
    line, = [c for c in commands() if "sphinx" in c]
    install, build = line.split(" && ")
    assert install == 'pip install -e ".[docs]"' and build in CI
    assert "-W" in build.split() and build.split()[-1] == "docs/_build/html"
    assert "python docs/browser_check.py" in CI


def test_readme_python_examples_run(tmp_path, monkeypatch):
    one_call, steps = blocks("python")[:2]
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(compile(one_call, "README.md", "exec"), namespace)
    res = namespace["res"]
    assert res.config.rho2 == 8 and res.config.noise.seed == 3
    assert (tmp_path / "runs" / "h2_rho8" / "results.json").is_file()
    exec(compile(steps, "README.md", "exec"), namespace)
    active, passive = namespace["active"], namespace["passive"]
    assert active.means.shape == passive.means.shape == (61, 1, 1)


def test_readme_scenario_file_builds_and_teaches(tmp_path):
    """The "Writing a scenario" file loads as a scenario and its helper learns the leader's goal
    θ* = 1 from θ̂₀ = 0 (faster when taught)."""
    code, = blocks("python", "def build(p)")
    path = tmp_path / "tug.py"
    path.write_text(code)
    scenario = intentdemo.load_scenario(str(path))
    assert [p.name for p in scenario.players] == ["leader", "helper"] and scenario.horizon == 30
    res = intentdemo.run({"scenario": str(path), "rho2": 4.0, "models": ["active", "passive"],
                          "plots": False})
    errors = {m: np.abs(r.estimate["helper"].mean["goal"] - 1.0) for m, r in res.runs.items()}
    assert errors["passive"][-1] < errors["passive"][0] == 1.0
    assert errors["active"].sum() < errors["passive"].sum()


def test_readme_config_file_loads_and_runs(tmp_path):
    """The "Configs" file is a valid config, and its θ* schedule switches 25 → 50 at t = 20."""
    code, = blocks("yaml")
    path = tmp_path / "mine.yaml"
    path.write_text(code)
    res = intentdemo.run(path, plots=False)
    assert res.config.rho2 == 4.0 and set(res.runs) == {"active", "passive", "complete"}
    theta = res.runs["active"].theta_true[:, 0]
    assert np.all(theta[:20] == 25.0) and np.all(theta[20:] == 50.0)


def test_readme_commands_run(tmp_path, monkeypatch):
    """Every ``intentdemo …`` line outside the Dask block runs and exits 0."""
    monkeypatch.chdir(tmp_path)
    lines = [c for c in commands() if c.startswith("intentdemo ") and "--scheduler" not in c]
    assert lines
    for line in lines:
        assert run_cli(line) == 0, line


def test_readme_dask_commands_are_accepted():
    """The Dask block: the sweep line parses with the command line's own parser and names a
    shipped config; the scheduler and worker options exist in the installed ``dask`` command."""
    pytest.importorskip("distributed")
    dask_block, = blocks("bash", "dask scheduler")
    for line in dask_block.strip().splitlines():
        words = shlex.split(line)
        if words[0] == "intentdemo":
            args = parser().parse_args(words[1:])
            assert args.scheduler.startswith("tcp://") and args.config in shipped_configs()
            continue
        assert words[0] == "dask"
        usage = subprocess.run([sys.executable, "-m", "dask", words[1], "--help"],
                               capture_output=True, text=True, check=True).stdout
        for option in (w for w in words if w.startswith("--")):
            assert option in usage, f"`dask {words[1]}` has no option {option}"


def test_every_shown_command_names_a_shipped_config_by_its_name():
    """Commands shown to users (README, docs, the configs' '# Run:' lines, --help) use the
    shipped-name form; a path under configs/ appears only where the text is about the checkout."""
    texts = {p: p.read_text() for p in [REPO / "README.md", *REPO.glob("docs/*.md"),
                                        *REPO.glob("configs/*.yaml")]}
    texts["--help"] = parser().format_help()
    for where, text in texts.items():
        for command in re.findall(r"intentdemo (?:run|sweep|compare|fit|init) (\S+)", text):
            assert not command.startswith("configs/"), (where, command)
    for path in REPO.glob("configs/*.yaml"):
        for line in path.read_text().splitlines():
            if line.startswith("# Run: intentdemo"):
                assert line.split()[4] == path.stem, (path.name, line)


def test_the_reproduce_checks_listed_are_every_check():
    """The README's ``--only CHECK ...`` list names every check of ``intentdemo reproduce``."""
    (listed,) = re.findall(r"runs some checks \(`([^`]*)`\)", README)
    assert listed.split() == [c.__name__.removeprefix("check_") for c in CHECKS]
