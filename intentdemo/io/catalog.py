"""What ships inside the package: the experiment configs (``intentdemo.configs``) and the
scenarios (``intentdemo.scenarios``), found by name with :mod:`importlib.resources`.

A config is named by a path or by a shipped name (``h2_lunar_lander``, with or without ``.yaml``);
an existing file always wins, so a user's ``h2_lunar_lander.yaml`` in the working folder is run
instead of the shipped one only when the path given names it.
"""

from __future__ import annotations

import importlib.resources
import re
from pathlib import Path

from .errors import ConfigError

CONFIG_SUFFIXES = (".yaml", ".yml")


def package_folder(package: str) -> Path:
    """The folder of an installed sub-package (configs and scenarios are plain files on disk)."""
    return Path(str(importlib.resources.files(package)))


def config_folder() -> Path:
    return package_folder("intentdemo.configs")


def scenario_folder() -> Path:
    return package_folder("intentdemo.scenarios")


def shipped_configs() -> dict[str, Path]:
    """Shipped config name → file, sorted by name."""
    return {p.stem: p for p in sorted(config_folder().iterdir()) if p.suffix in CONFIG_SUFFIXES}


def shipped_scenarios() -> dict[str, Path]:
    """Shipped scenario name → file, sorted by name."""
    return {p.stem: p for p in sorted(scenario_folder().glob("*.py")) if not p.stem.startswith("_")}


def description(path: Path) -> str:
    """A file's description: the first sentence of a config's opening comment block, of a
    scenario's docstring ('' when it has none). The file is read, never run."""
    text = path.read_text(encoding="utf-8")
    if path.suffix == ".py":
        import ast
        return first_sentence(ast.get_docstring(ast.parse(text)) or "")
    block = []
    for line in text.splitlines():
        if not line.lstrip().startswith("#") or line.lstrip("# ").startswith("Run:"):
            break
        block.append(line.lstrip().lstrip("#").strip())
    return first_sentence("\n".join(block))


def first_sentence(text: str) -> str:
    """The first sentence of the first paragraph of ``text``, its lines joined: up to the first
    '.', '!' or '?' outside brackets that is followed by a space and no lower-case Latin letter (so
    'e.g. the' and 'linspace(0.1, 0.9)' do not end it)."""
    paragraph = " ".join(text.strip().split("\n\n")[0].split())
    depth = 0
    for k, c in enumerate(paragraph):
        depth += (c in "([{") - (c in ")]}")
        rest = paragraph[k + 1:k + 3]
        if c in ".!?" and depth == 0 and rest[:1] == " " and not (rest[1:].isascii() and rest[1:].islower()) \
                and not re.search(r"\b(e\.g|i\.e|cf|vs)$", paragraph[:k]):
            return paragraph[:k + 1]
    return paragraph


def resolve_config(name_or_path: str | Path) -> Path:
    """The config file for a path (if it exists) or a shipped config name."""
    path = Path(name_or_path)
    if path.is_file():
        return path
    if path.exists():
        raise ConfigError(f"config {path} is not a file")
    shipped = shipped_configs()
    name = path.stem if path.suffix in CONFIG_SUFFIXES else path.name
    if path.parent == Path(".") and name in shipped:
        return shipped[name]
    raise ConfigError(f"config file not found: {path} (nor is it a shipped config: "
                      f"{', '.join(shipped)}; see 'intentdemo configs')")
