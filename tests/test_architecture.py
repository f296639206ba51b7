"""The package's architecture (docs/architecture.md), read from the code's own imports.

The layer contract is written once, in pyproject.toml's ``[tool.importlinter]`` (which
``lint-imports`` checks in CI); this test reads the same contract and checks it on the import
graph itself (every ``import`` of an intentdemo module, at module level or inside a function), so it
needs no tool. It also checks what the contract cannot say: no import cycle, no import of an
intentdemo module inside a function (outside the command line), no folder of more than a dozen
modules, ``import intentdemo`` loading none of the lazily loaded packages, and the public API.
"""

from __future__ import annotations

import ast
import subprocess
import sys
import tomllib
from collections import defaultdict
from pathlib import Path

import pytest

import intentdemo

REPO = Path(__file__).resolve().parent.parent
PACKAGE = REPO / "intentdemo"
SHIPPED = ("intentdemo.scenarios", "intentdemo.configs", "intentdemo.benchmarks")  # data, not layers
#: the public API: every name a user reaches as ``intentdemo.<name>`` (README, examples, scenarios)
PUBLIC = ["ConfigError", "ExperimentConfig", "GaussianBelief", "GradientMLE", "IntentDemoError",
          "Quantity", "Results", "Scenario", "ScenarioBuilder", "ScenarioError", "SolverError",
          "compare", "fit", "load_results", "load_scenario", "run", "sweep", "__version__"]


def _modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(REPO).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def _imports() -> list[tuple[str, str, bool]]:
    """(importer, imported intentdemo module, inside a function) for every import statement."""
    found = []
    for mod, path in MODULES.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        package = mod if path.name == "__init__.py" else mod.rsplit(".", 1)[0]

        def visit(node, in_function):
            for child in ast.iter_child_nodes(node):
                inner = in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef,
                                                          ast.Lambda))
                targets = []
                if isinstance(child, ast.Import):
                    targets = [a.name for a in child.names]
                elif isinstance(child, ast.ImportFrom):
                    base = child.module or ""
                    if child.level:
                        up = package.split(".")[:len(package.split(".")) - child.level + 1]
                        base = ".".join(up + ([child.module] if child.module else []))
                    targets = [base] + [f"{base}.{a.name}" for a in child.names]
                for target in targets:
                    hit = max((m for m in MODULES if target == m or target.startswith(m + ".")),
                              key=len, default=None)
                    if hit and hit != mod and not mod.startswith(hit + "."):
                        found.append((mod, hit, inner))
                visit(child, inner)
        visit(tree, False)
    return found


IMPORTS = _imports()


def _layer_contract() -> list[list[str]]:
    """The layers of pyproject.toml's import-linter contract, highest first, siblings grouped."""
    config = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["importlinter"]
    contract = next(c for c in config["contracts"] if c["type"] == "layers")
    return [[s.strip() for s in layer.split("|")] for layer in contract["layers"]]


def _layer_of(mod: str, layers) -> tuple[int, str] | None:
    for rank, siblings in enumerate(layers):
        for s in siblings:
            if mod == s or mod.startswith(s + "."):
                return rank, s
    return None


def test_every_module_is_in_a_layer():
    layers = _layer_contract()
    loose = [m for m in MODULES if m != "intentdemo" and not m.startswith(SHIPPED)
             and _layer_of(m, layers) is None]
    assert not loose, f"modules outside the layer contract: {loose}"


def test_no_layer_imports_a_higher_one_or_an_independent_sibling():
    layers = _layer_contract()
    wrong = []
    for mod, target, _ in IMPORTS:
        a, b = _layer_of(mod, layers), _layer_of(target, layers)
        if a is None or b is None or a[1] == b[1]:
            continue
        if b[0] < a[0] or b[0] == a[0]:        # a higher layer, or a sibling in the same layer
            wrong.append(f"{mod} -> {target}")
    assert not wrong, "imports against the layer contract:\n" + "\n".join(wrong)


def test_the_contract_sees_imports():
    """The check above is not vacuous: it sees the pipeline's real edges."""
    edges = {(m, t) for m, t, _ in IMPORTS}
    assert ("intentdemo.experiment.pipeline", "intentdemo.games.equilibrium") in edges
    assert ("intentdemo.games.equilibrium", "intentdemo.solvers.ilqgames") in edges
    assert any(m == "intentdemo.cli" and inner for m, _, inner in IMPORTS)   # the CLI's lazy ones


def test_no_import_cycle():
    graph = defaultdict(set)
    for mod, target, _ in IMPORTS:
        if mod != "intentdemo":           # the package face re-exports; nothing imports it back
            graph[mod].add(target)
    index, low, stack, on, cycles = {}, {}, [], set(), []

    def strong(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in list(graph):
        if v not in index:
            strong(v)
    assert not cycles, f"import cycles: {cycles}"


def test_no_intentdemo_import_inside_a_function_outside_the_cli():
    """Imports inside functions are for documented lazy loads of heavy third-party packages
    (matplotlib, scipy, distributed), never of this package's own modules (they hide cycles)."""
    hidden = [f"{m} -> {t}" for m, t, inner in IMPORTS if inner and m != "intentdemo.cli"]
    assert not hidden, "function-level imports of intentdemo modules:\n" + "\n".join(hidden)


def test_no_folder_holds_more_than_a_dozen_modules():
    counts = defaultdict(int)
    for mod, path in MODULES.items():
        if path.name != "__init__.py":
            counts[str(path.parent.relative_to(REPO))] += 1
    assert max(counts.values()) <= 12, dict(counts)


def test_import_loads_no_lazy_package():
    """``import intentdemo`` (and a sweep's main process) loads neither matplotlib nor scipy nor
    distributed: the figures load pyplot on first use (:mod:`intentdemo.figures.canvas`)."""
    code = ("import sys, intentdemo, intentdemo.cli, intentdemo.studies.sweep; "
            "print(sorted({m.split('.')[0] for m in sys.modules} & {'matplotlib', 'scipy', 'distributed'}))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_public_api_is_pinned():
    assert sorted(intentdemo.__all__) == sorted(PUBLIC)
    for name in PUBLIC:
        assert getattr(intentdemo, name) is not None
    assert callable(intentdemo.run) and callable(intentdemo.fit) and callable(intentdemo.sweep)


@pytest.mark.parametrize("folder", ["examples", "scenarios"])
def test_examples_and_scenarios_use_names_that_exist(folder):
    """Every ``from intentdemo… import name`` of the examples and shipped scenario files resolves
    (the README's are run by tests/test_readme.py)."""
    import importlib
    for path in sorted((REPO / folder).glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("intentdemo"):
                module = importlib.import_module(node.module)
                for alias in node.names:
                    assert hasattr(module, alias.name), f"{path.name}: {node.module}.{alias.name}"
