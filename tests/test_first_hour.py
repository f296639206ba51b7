"""A researcher's first hour (issue 28): what a newcomer reads and types, pinned. Commands and
text (items 1–7), inputs that slipped through (12–15) and trust (16); the figures (8–11) are
pinned in tests/test_figures.py."""

import json
import re

import numpy as np
import pytest

from intentdemo.cli import main, parser
from intentdemo.experiment.config import SweepConfig
from intentdemo.io.catalog import shipped_configs
from intentdemo.studies.sweep import summarize

from conftest import REPO


def run_cli(capsys, *argv) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


# -- 2. where results go ----------------------------------------------------------------------------
def test_a_copied_config_writes_to_the_named_default_folder_and_says_so(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    code, out, _ = run_cli(capsys, "init", "h2_lunar_lander", "mine")
    assert code == 0 and "results go to runs/h2_lunar_lander in the current folder" in out
    code, out, _ = run_cli(capsys, "run", "mine/h2_lunar_lander.yaml", "--set", "plots=false")
    assert code == 0 and (tmp_path / "runs" / "h2_lunar_lander" / "results.json").is_file()
    assert out.splitlines()[-1] == ("wrote runs/h2_lunar_lander/: results.json, config.yaml (the "
                                    "default --out: runs/<config name> in the current folder)")
    code, out, _ = run_cli(capsys, "run", "h2_lunar_lander", "--out", "here")
    assert out.splitlines()[-1] == "wrote here/: results.json, config.yaml, 5 figures"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["here", "mine", "runs"]  # no lock left
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == ["h2_lunar_lander"]
    for command in ("run", "sweep", "compare", "fit"):
        text = " ".join(parser()._subparsers._group_actions[0].choices[command].format_help().split())
        assert "default runs/<config name> in the current folder, wherever the config file is" in text


# -- 3. the summary's steps→θ* column -------------------------------------------------------------
def test_the_run_summary_explains_its_steps_column(tmp_path, capsys):
    code, out, _ = run_cli(capsys, "run", "h2_lunar_lander", "--out", str(tmp_path / "o"),
                           "--set", "plots=false", "--set", "metrics.convergence_fraction=0.1")
    lines = out.splitlines()
    legend = next(k for k, line in enumerate(lines) if line.startswith("steps→θ*:"))
    assert lines[legend - 1].startswith("complete")                 # right under the table
    assert lines[legend] == ("steps→θ*: per θ* segment, the steps until ‖θ̂ − θ*‖ ≤ 0.1 × its value "
                             "at the segment start (\"-\": never; metrics.convergence_fraction)")


# -- 5. listings, help, messages ------------------------------------------------------------------
def test_configs_lists_whole_sentences_in_aligned_wrapped_columns(capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "100")
    code, out, _ = run_cli(capsys, "configs")
    lines = out.splitlines()
    indent = max(map(len, shipped_configs())) + 2
    assert code == 0 and all(len(line) <= 100 for line in lines)
    entries = []
    for line in lines:
        if line[:1] != " ":
            name, text = line[:indent].strip(), line[indent:]
            entries.append([name, text])
        else:
            assert line[:indent].strip() == "" and line[indent] != " "   # under its column
            entries[-1][1] += " " + line[indent:]
    assert [n for n, _ in entries] == list(shipped_configs())
    for name, text in entries:
        assert text.endswith("."), (name, text)                      # never cut mid-sentence
    described = dict(entries)
    assert described["h2_lunar_lander"] == ("Paper H2: the pre-computed teaching law π̄¹ conveys an "
                                            "unforeseen change of intent.")
    assert described["h1_bimanual_ratio_sweep"].endswith("of the left arm's demonstration.")


def test_scenarios_of_a_file_without_docstring_says_so(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "300")
    (tmp_path / "bare.py").write_text("from intentdemo import ScenarioBuilder\nPARAMETERS = {}\n"
                                      "def build(p):\n    pass\n")
    code, out, _ = run_cli(capsys, "scenarios", str(tmp_path / "bare.py"))
    assert code == 0
    assert out.splitlines()[-1].split(None, 1) == [str(tmp_path / "bare.py"),
                                                  "(no description: the file has no docstring)"]


def test_help_is_plain_text_with_shipped_name_examples():
    text = parser().format_help()
    assert "``" not in text and ":mod:" not in text and ":func:" not in text
    assert "intentdemo run h2_lunar_lander" in text and "configs/" not in text
    assert "'scenario:' may name a Python file" in text


def test_init_names_every_existing_file_in_the_plural(tmp_path, capsys):
    assert main(["init", "h2_lunar_lander", str(tmp_path), "--with-scenario"]) == 0
    code, _, err = run_cli(capsys, "init", "h2_lunar_lander", str(tmp_path), "--with-scenario")
    assert code == 2 and err.strip() == (f"error: intentdemo init: {tmp_path}/h2_lunar_lander.yaml, "
                                         f"{tmp_path}/lunar_lander.py exist (use --force to overwrite)")
    code, _, err = run_cli(capsys, "init", "h2_lunar_lander", str(tmp_path))
    assert "h2_lunar_lander.yaml exists (use --force" in err


def test_sweep_summary_prints_values_as_short_as_the_grid_allows():
    grid = [float(v) for v in np.linspace(0.1, 0.9, 10)] + [2.0]
    rows = [{"point": k, "status": "ok", "model": "active", "parameters.theta": v, "regret.a": 1.0}
            for k, v in enumerate(grid)]
    text = summarize(rows, SweepConfig(grid={"parameters.theta": grid}), len(rows), len(rows))
    first = [line.split()[0] for line in text.splitlines()[2:2 + len(rows)]]
    assert first == ["0.1", "0.189", "0.278", "0.367", "0.456", "0.544", "0.633", "0.722", "0.811",
                     "0.9", "2"]


def test_plot_of_a_missing_folder_says_no_such_folder(tmp_path, capsys):
    code, _, err = run_cli(capsys, "plot", str(tmp_path / "nope"))
    assert code == 2 and err.strip() == f"error: {tmp_path / 'nope'}: no such folder"


@pytest.mark.parametrize("override, message", [
    ("noise.sigma={bob: 1}", "key 'noise.sigma.bob': no such player"),
    ("parameters.theta=[1, 2]", "key 'parameters.theta': expected a list of 1 entries"),
    ("theta_schedule=[{t: 100, theta: [1]}]", "key 'theta_schedule[0]': t = 100 is outside the horizon"),
])
def test_an_error_found_with_the_scenario_names_the_set_override(override, message, tmp_path, capsys):
    code, _, err = run_cli(capsys, "run", "h2_lunar_lander", "--set", override, "--out", str(tmp_path))
    assert code == 2 and err.startswith(f"error: h2_lunar_lander --set {override}: {message}")


# -- 15. a recursive YAML alias -------------------------------------------------------------------
@pytest.mark.parametrize("value", ["&a [*a]", "&a {x: *a}"])
def test_a_recursive_alias_in_a_set_value_is_a_config_error(value, tmp_path, capsys):
    code, _, err = run_cli(capsys, "run", "h2_lunar_lander", "--set", f"parameters={value}",
                           "--out", str(tmp_path / "o"))
    assert code == 2 and "internal error" not in err
    assert err.strip() == (f"error: --set 'parameters={value}': the value, line 1: the alias *a "
                           "refers to the block it is inside (&a, line 1): a recursive structure "
                           "is no config value")


def test_a_recursive_alias_in_a_file_names_its_lines(tmp_path, capsys):
    cfg = tmp_path / "rec.yaml"
    cfg.write_text("scenario: lunar_lander\nparameters: &p\n  mle_step: 0.3\n  x0: *p\n")
    code, _, err = run_cli(capsys, "run", str(cfg), "--out", str(tmp_path / "o"))
    assert code == 2 and err.strip() == (f"error: {cfg}, line 4: the alias *p refers to the block it "
                                         "is inside (&p, line 2): a recursive structure is no config "
                                         "value")
    cfg.write_text("scenario: lunar_lander\nrho2: &r 2.0\nrho1: *r\nplots: false\n")   # no cycle: fine
    assert main(["run", str(cfg), "--out", str(tmp_path / "o")]) == 0


# -- 16. a config's scenario file is code -----------------------------------------------------------
SHADOW = "import pathlib\npathlib.Path({marker!r}).write_text('ran')\nPARAMETERS = {{}}\n" \
         "def build(p):\n    raise SystemExit('the shadow ran')\n"


def test_a_shipped_config_never_runs_a_scenario_file_of_the_current_folder(tmp_path, monkeypatch, capsys):
    marker = tmp_path / "marker"
    for name in ("lunar_lander.py", "h2_lunar_lander.py"):
        (tmp_path / name).write_text(SHADOW.format(marker=str(marker)))
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))                   # even on the import path
    code, out, _ = run_cli(capsys, "run", "h2_lunar_lander", "--out", "out", "--set", "plots=false")
    assert code == 0 and not marker.exists()
    assert json.loads((tmp_path / "out" / "results.json").read_text())["scenario"]["source"] == "lunar_lander"
    assert main(["plot", "out"]) == 0 and not marker.exists()    # the scene: the shipped hooks
    assert main(["sweep", "h1_bimanual_ratio_sweep", "--out", "sw", "--workers", "1",
                 "--set", "sweep.grid.ratio=[1]", "--set", "plots=false"]) == 0
    assert not marker.exists()
    # a copied config whose scenario file is missing: looked for beside the config, nowhere else
    assert main(["init", "h2_lunar_lander", "mine", "--with-scenario"]) == 0
    (tmp_path / "mine" / "lunar_lander.py").unlink()
    capsys.readouterr()
    code, _, err = run_cli(capsys, "run", "mine/h2_lunar_lander.yaml", "--out", "o2")
    assert code == 2 and not marker.exists()
    assert f"scenario file {tmp_path / 'mine' / 'lunar_lander.py'} not found" in err
    # named explicitly (a path), the file does run: that is what a path means
    code, _, err = run_cli(capsys, "run", "h2_lunar_lander", "--set", "scenario=lunar_lander.py", "--out", "o3")
    assert code == 2 and marker.exists() and "the shadow ran" in err


def test_the_trust_note_is_where_users_read():
    readme, errors = (REPO / "README.md").read_text(), (REPO / "docs" / "errors.md").read_text()
    for text in (readme, errors):
        flat = " ".join(text.split())
        assert re.search(r"runs when the config is loaded", flat)
        assert "never one in the current folder" in flat
