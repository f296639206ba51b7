"""Observed play for the learner fit: the states x_t and every player's executed controls u_t,
t = 0..K−1, read from a results.json run, a bare RUN block or a CSV file (docs/inference.md)."""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..io.errors import ConfigError
from ..io.results import load_results
from ..io.runs import Run
from ..model.interaction import informed


@dataclass
class Observations:
    """An observed interaction: x_t and the joint executed controls u_t for t = 0..K−1."""

    x: np.ndarray                    # (K, n)
    u: np.ndarray                    # (K, M), players' controls in the scenario's order
    estimates: np.ndarray | None = None  # (K+1, N_uncertain, d) recorded learner means (plots only)
    source: str = ""

    @property
    def steps(self) -> int:
        return self.u.shape[0]


def _bad(where: str, msg: str) -> ConfigError:
    return ConfigError(f"{where}: {msg}")


def _finite_rows(arr: np.ndarray, where: str, what: str) -> None:
    bad = ~np.isfinite(arr)
    if bad.any():
        t, k = np.argwhere(bad)[0]
        raise _bad(where, f"{what} is not a finite number at step t = {t} (column {k})")


def observations_from_run(block: dict, scenario, where: str) -> Observations:
    """From a results.json RUN block: ``x`` (K or K+1 rows of n states) and ``u`` {player: K×mᵢ}."""
    sc = scenario
    if not isinstance(block, dict) or "x" not in block or "u" not in block:
        raise _bad(where, "expected a run with keys 'x' and 'u' (a RUN block of results.json)")
    try:
        x = np.array([[np.nan if v is None else v for v in row] for row in block["x"]], float)
    except (TypeError, ValueError):
        raise _bad(where, "'x' must be a list of rows of numbers") from None
    if x.ndim != 2 or x.shape[1] != sc.n:
        raise _bad(where, f"'x' has shape {x.shape}, expected rows of {sc.n} states "
                          f"({', '.join(sc.state_names)})")
    if not isinstance(block["u"], dict):
        raise _bad(where, "'u' must map each player's name to its controls")
    missing = [p.name for p in sc.players if p.name not in block["u"]]
    if missing:
        raise _bad(where, f"'u' has no controls of player(s) {', '.join(missing)} "
                          f"(players: {', '.join(p.name for p in sc.players)})")
    unknown = sorted(set(block["u"]) - {p.name for p in sc.players})
    if unknown:
        raise _bad(where, f"'u' has controls of unknown player '{unknown[0]}' "
                          f"(players: {', '.join(p.name for p in sc.players)})")
    parts = []
    for p in sc.players:
        try:
            u = np.array([[np.nan if v is None else v for v in np.atleast_1d(row)]
                          for row in block["u"][p.name]], float)
        except (TypeError, ValueError):
            raise _bad(where, f"'u.{p.name}' must be a list of rows of numbers") from None
        if u.ndim != 2 or u.shape[1] != p.m:
            raise _bad(where, f"'u.{p.name}' has shape {u.shape}, expected rows of {p.m} controls "
                              f"({', '.join(p.control_names)})")
        _finite_rows(u, where, f"'u.{p.name}'")
        parts.append(u)
    K = parts[0].shape[0]
    if any(u.shape[0] != K for u in parts):
        raise _bad(where, "the players' controls have different numbers of steps: "
                          + ", ".join(f"{p.name} {u.shape[0]}" for p, u in zip(sc.players, parts)))
    if x.shape[0] not in (K, K + 1):
        raise _bad(where, f"'x' has {x.shape[0]} rows; {K} steps of controls need {K} or {K + 1}")
    _finite_rows(x[:K], where, "'x'")
    estimates = None
    est = block.get("estimate")
    if isinstance(est, dict) and all(p.name in est for p in sc.players if p.uncertain):
        try:
            estimates = np.stack([np.asarray(est[p.name]["mean"], float)
                                  for p in sc.players if p.uncertain], axis=1)
        except (TypeError, ValueError, KeyError):
            estimates = None
    return Observations(x[:K], np.hstack(parts), estimates, where)


def observations_from_csv(path: Path, scenario) -> Observations:
    """From a CSV with a header: one column per state (its name) and per control
    (``player.control``), one row per step; an optional ``t`` column is ignored, and a last row
    with only the states (the final state) is allowed."""
    sc, where = scenario, str(path)
    with Path(path).open(newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        raise _bad(where, "the CSV file is empty")
    head = [h.strip() for h in rows[0]]
    controls = [f"{p.name}.{c}" for p in sc.players for c in p.control_names]
    unknown = [h for h in head if h not in (*sc.state_names, *controls, "t")]
    if unknown:
        raise _bad(where, f"unknown column '{unknown[0]}' (columns: t, {', '.join(sc.state_names)}, "
                          f"{', '.join(controls)})")
    for p in sc.players:
        cols = [f"{p.name}.{c}" for c in p.control_names]
        if not any(c in head for c in cols):
            raise _bad(where, f"no control columns of player '{p.name}' ({', '.join(cols)})")
    missing = [c for c in (*sc.state_names, *controls) if c not in head]
    if missing:
        raise _bad(where, f"missing column '{missing[0]}'")
    data = rows[1:]
    if any(len(r) != len(head) for r in data):
        k = next(k for k, r in enumerate(data) if len(r) != len(head))
        raise _bad(where, f"row {k + 2} has {len(data[k])} cells, the header {len(head)}")

    def column(name):
        k = head.index(name)
        out = []
        for i, r in enumerate(data):
            cell = r[k].strip()
            try:
                out.append(float(cell) if cell else np.nan)
            except ValueError:
                raise _bad(where, f"column '{name}', row {i + 2}: '{cell}' is not a number") from None
        return np.array(out)

    x = np.column_stack([column(s) for s in sc.state_names]) if data else np.zeros((0, sc.n))
    u = np.column_stack([column(c) for c in controls]) if data else np.zeros((0, len(controls)))
    if len(u) and np.all(np.isnan(u[-1])):
        u = u[:-1]
    if len(u) == 0:
        raise _bad(where, "no steps with controls")
    for j, c in enumerate(controls):
        bad = np.nonzero(~np.isfinite(u[:, j]))[0]
        if bad.size:
            raise _bad(where, f"column '{c}' is empty or not finite at step t = {bad[0]} (row {bad[0] + 2})")
    for j, s in enumerate(sc.state_names):
        bad = np.nonzero(~np.isfinite(x[:len(u), j]))[0]
        if bad.size:
            raise _bad(where, f"column '{s}' is empty or not finite at step t = {bad[0]} (row {bad[0] + 2})")
    return Observations(x[:len(u)], u, None, where)


def load_observations(path, scenario, model: str | None = None) -> Observations:
    """Read RUN.json (a results.json, with ``model`` choosing its run; default ``active``, or a
    bare RUN block) or a CSV (:func:`observations_from_csv`)."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"observation file not found: {path}")
    if path.suffix.lower() == ".csv":
        return observations_from_csv(path, scenario)
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise _bad(str(path), f"not valid JSON ({exc}); give a results.json, a RUN block or a .csv") from None
    if isinstance(data, dict) and data.get("arrays"):     # compact storage: runs in results.npz
        data = load_results(path).to_dict()
    if isinstance(data, dict) and "models" in data:
        runs = data["models"]
        name = model or ("active" if "active" in runs else next(iter(runs), None))
        if name not in runs:
            raise _bad(str(path), f"no run of model '{name}' (models: {', '.join(runs)})")
        if informed(name):
            raise _bad(str(path), f"in the '{name}' model the uncertain players act on θ*, not on "
                                  "their estimates: there are no estimate dynamics to infer")
        sc_name = data.get("scenario", {}).get("name")
        if sc_name and sc_name != scenario.name:
            raise _bad(str(path), f"the run is of scenario '{sc_name}', the config's is '{scenario.name}'")
        return observations_from_run(runs[name], scenario, f"{path}: model '{name}'")
    if model is not None:
        raise _bad(str(path), f"--model {model} given, but the file is a single run (no 'models')")
    return observations_from_run(data, scenario, str(path))


def as_observations(observations, scenario, model: str | None = None) -> Observations:
    """``observations`` as :class:`Observations`: itself, a :class:`~intentdemo.io.runs.Run`, a
    RUN block dict, or a path to a RUN.json / results.json (``model`` choosing its run) / CSV."""
    if isinstance(observations, Observations):
        return observations
    if isinstance(observations, Run):
        return Observations(np.asarray(observations.x)[:-1], np.asarray(observations.u),
                            observations.means, "run")
    if isinstance(observations, dict):
        return observations_from_run(observations, scenario, "observations")
    return load_observations(observations, scenario, model)
