"""docs/yaml_reference.md lists exactly the config keys the code accepts, with their types and
defaults: a key in the code but not in the docs (or the reverse) fails here."""

import re

import yaml

from intentdemo.cli import main
from intentdemo.experiment.config import ExperimentConfig, from_dict, reference_markdown, reference_rows

from conftest import REPO


def documented_rows():
    text = (REPO / "docs" / "yaml_reference.md").read_text()
    return [line for line in text.splitlines() if re.match(r"\| `", line)]


def test_every_code_key_is_documented_and_every_documented_key_exists():
    doc_keys = [re.match(r"\| `([^`]+)`", line).group(1) for line in documented_rows()]
    code_keys = [row[0] for row in reference_rows()]
    assert sorted(set(code_keys) - set(doc_keys)) == []
    assert sorted(set(doc_keys) - set(code_keys)) == []


def test_documented_types_defaults_and_meanings_match_the_code():
    expected = [line for line in reference_markdown().splitlines() if line.startswith("| `")]
    assert documented_rows() == expected


def test_documented_defaults_load_back_to_the_code_defaults():
    """A config spelling out every documented key with its documented default loads, and equals
    the default config."""
    data = {}
    for key, tp, default, meaning in reference_rows():
        assert meaning, f"config key '{key}' has no #: comment"
        if "[]" in key or tp == "mapping":
            continue
        *path, leaf = key.split(".")
        node = data
        for part in path:
            node = node.setdefault(part, {})
        node[leaf] = float("inf") if default == "inf" else yaml.safe_load(default)
    data["scenario"] = "lunar_lander"
    assert from_dict(ExperimentConfig, data, "test.yaml") == ExperimentConfig(scenario="lunar_lander")


def test_the_reference_command_prints_the_documented_table(capsys):
    """`intentdemo reference` (the generator of the table) prints exactly the table in the docs."""
    assert main(["reference"]) == 0
    printed = capsys.readouterr().out
    assert printed == reference_markdown()
    assert printed in (REPO / "docs" / "yaml_reference.md").read_text()
