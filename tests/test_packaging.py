"""The installed package: one import name, shipped configs and scenarios by name, provenance,
--set overrides, and no import-time side effects. (CI also installs the built wheel into a fresh
venv and runs the commands from outside the checkout: .ci/run.)"""

import hashlib
import json
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
import yaml

from intentdemo import __version__
from intentdemo.io.catalog import resolve_config, shipped_configs, shipped_scenarios
from intentdemo.cli import main
from intentdemo.experiment.config import load_config
from intentdemo.io.errors import ConfigError
from intentdemo.io.provenance import config_sha256

REPO = Path(__file__).resolve().parent.parent


def test_every_package_folder_ships_under_intentdemo():
    """pyproject lists every folder with an __init__.py, all of them inside ``intentdemo``."""
    tool = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    mapped = {pkg: REPO / folder for pkg, folder in tool["package-dir"].items()}
    found = {"intentdemo." + ".".join(p.parent.relative_to(REPO / "intentdemo").parts)
             for p in (REPO / "intentdemo").rglob("__init__.py")}
    found = {name.rstrip(".") for name in found} | set(mapped)
    assert set(tool["packages"]) == found
    assert all(p == "intentdemo" or p.startswith("intentdemo.") for p in tool["packages"])
    assert {p.name for p in mapped.values()} == {"scenarios", "configs", "benchmarks"}


def test_shipped_configs_and_scenarios_are_the_repository_folders():
    assert set(shipped_configs()) == {p.stem for p in (REPO / "configs").glob("*.yaml")}
    assert set(shipped_scenarios()) == {p.stem for p in (REPO / "scenarios").glob("*.py")
                                        if not p.stem.startswith("_")}


def test_config_by_name_and_local_file_wins(tmp_path, monkeypatch):
    shipped = shipped_configs()["h2_lunar_lander"]
    assert resolve_config("h2_lunar_lander") == shipped
    assert resolve_config("h2_lunar_lander.yaml") == shipped
    monkeypatch.chdir(tmp_path)
    local = tmp_path / "h2_lunar_lander.yaml"
    local.write_text("scenario: lunar_lander\nrho2: 7\n")
    assert resolve_config("h2_lunar_lander.yaml") == Path("h2_lunar_lander.yaml")   # the path exists
    assert resolve_config("h2_lunar_lander") == shipped          # a bare name is the shipped config
    assert load_config("h2_lunar_lander.yaml").rho2 == 7.0
    with pytest.raises(ConfigError, match="nor is it a shipped config: .*h2_lunar_lander"):
        resolve_config("h9_nothing")
    with pytest.raises(ConfigError, match="config file not found: sub/h2_lunar_lander.yaml"):
        resolve_config("sub/h2_lunar_lander.yaml")               # a path is never a name


def test_overrides_are_validated_like_file_keys():
    cfg = load_config("h2_lunar_lander", {"rho2": 8, "noise.seed": 3, "parameters.alpha": 0.2,
                                          "solver.game.max_iterations": 7})
    assert (cfg.rho2, cfg.noise.seed, cfg.parameters["alpha"], cfg.solver.game.max_iterations) == \
        (8.0, 3, 0.2, 7)
    cases = {"noise.seed": ("abc", "--set noise.seed=abc: key 'noise.seed': expected an integer"),
             "solver.gme.max_iterations": (3, "--set solver.gme.max_iterations=3: unknown key 'solver.gme'"),
             "rho2.x": (1, "--set rho2.x=1: 'rho2' is not a block"),
             "rho2": (-1, "--set rho2=-1: key 'rho2': must be in [0, inf)")}
    for key, (value, message) in cases.items():
        with pytest.raises(ConfigError) as err:
            load_config("h2_lunar_lander", {key: value}, origin="--set")
        assert message in str(err.value)


def test_cli_set_and_resolved_config_and_provenance(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "h2_lunar_lander", "--out", str(out), "--set", "plots=false",
                 "--set", "rho2=8", "--set", "noise.sigma={human: 0.1}"]) == 0
    written = yaml.safe_load((out / "config.yaml").read_text())
    assert written["rho2"] == 8.0 and written["noise"]["sigma"] == {"human": 0.1}
    data = json.loads((out / "results.json").read_text())
    prov = data["provenance"]
    assert prov["intentdemo"] == __version__ and prov["config_sha256"] == config_sha256(written)
    assert prov["config_sha256"] == hashlib.sha256(
        json.dumps(written, sort_keys=True, separators=(",", ":")).encode()).hexdigest()
    assert {"casadi", "ipopt", "numpy", "python", "platform", "git_commit"} <= set(prov)
    assert prov["ipopt"].count(".") == 2
    if (REPO / ".git").exists():                  # a checkout (CI's clone too): its commit
        head = subprocess.run(["git", "-C", str(REPO), "rev-parse", "HEAD"], capture_output=True,
                              text=True).stdout.strip()
        assert prov["git_commit"] == head
    capsys.readouterr()
    assert main(["run", "h2_lunar_lander", "--out", str(out), "--set", "rho2"]) == 2
    assert "--set 'rho2': expected KEY=VALUE" in capsys.readouterr().err


def test_configs_init_and_scenarios_commands(tmp_path, capsys, monkeypatch):
    assert main(["configs"]) == 0
    listing = capsys.readouterr().out
    assert "h2_lunar_lander" in listing and "Paper H2: the pre-computed teaching law" in listing
    assert main(["init", "h2_lunar_lander", str(tmp_path / "mine"), "--with-scenario"]) == 0
    copied = tmp_path / "mine" / "h2_lunar_lander.yaml"
    assert yaml.safe_load(copied.read_text())["scenario"] == "lunar_lander.py"
    assert (tmp_path / "mine" / "lunar_lander.py").read_text() == \
        shipped_scenarios()["lunar_lander"].read_text()
    assert main(["init", "h2_lunar_lander", str(tmp_path / "mine")]) == 2      # no silent overwrite
    assert "exists (use --force" in capsys.readouterr().err
    monkeypatch.chdir(tmp_path / "mine")                          # runs unchanged from DIR
    assert main(["run", "h2_lunar_lander.yaml", "--out", "out", "--set", "plots=false"]) == 0
    data = json.loads((tmp_path / "mine" / "out" / "results.json").read_text())
    assert data["scenario"]["source"] == str(tmp_path / "mine" / "lunar_lander.py")
    capsys.readouterr()
    assert main(["scenarios", "lunar_lander.py"]) == 0
    listing = capsys.readouterr().out
    assert "platooning" in listing and "lunar_lander.py" in listing
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0 and capsys.readouterr().out.strip() == f"intentdemo {__version__}"


def test_import_leaves_the_matplotlib_backend_alone():
    """Importing every module of the package selects no backend (a notebook keeps its own)."""
    code = ("import matplotlib, pkgutil, importlib; matplotlib.use('svg')\n"
            "for name in ('intentdemo', 'intentdemo.scenarios', 'intentdemo.benchmarks'):\n"
            "    pkg = importlib.import_module(name)\n"
            "    for m in pkgutil.walk_packages(pkg.__path__, name + '.'):\n"
            "        if not m.name.endswith('__main__'): importlib.import_module(m.name)\n"
            "print(matplotlib.get_backend())")
    env = {k: v for k, v in __import__("os").environ.items() if k != "MPLBACKEND"}
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                          cwd=REPO.parent, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().lower() == "svg"
