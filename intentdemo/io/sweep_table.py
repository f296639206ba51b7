"""The files of a sweep folder: ``points/<index>-<hash>.json`` (a point's results.json content plus
its ``sweep`` section), ``points/<index>-<hash>.error.json`` (a failed point) and ``sweep.csv``
(one row per point and interaction model, docs/sweeps.md), written by
:func:`intentdemo.studies.sweep.run_sweep` and read back here without solving."""

from __future__ import annotations

import csv
import hashlib
import io
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .output import write_text

RATIO = "ratio"  #: the sweep pseudo-key: ρ2 = ratio·ρ1 of the point


@dataclass(frozen=True)
class Point:
    """One sweep point: its index, the swept values, its full config mapping and its file id
    ``<index>-<hash of the config>``; ``numbers``: its scenario's numbers as the plan built it
    (:class:`~intentdemo.model.scenario.ScenarioNumbers`: a worker that has built a scenario of
    that structure needs not build this one)."""

    index: int
    values: dict[str, Any]
    config: dict
    where: str
    id: str
    numbers: Any = None


def make_point(index: int, values: dict, config: dict, where: str, numbers=None) -> Point:
    blob = json.dumps(config, sort_keys=True, default=str).encode()
    return Point(index, values, config, where, f"{index:04d}-{hashlib.sha1(blob).hexdigest()[:10]}",
                 numbers)


# -- rows -----------------------------------------------------------------------------------------
def cell(value):
    """A swept value as a table cell: a number for scalars and one-element lists, else JSON."""
    if isinstance(value, list) and len(value) == 1 and not isinstance(value[0], list):
        value = value[0]
    return value if isinstance(value, (int, float, str)) else json.dumps(value)


#: largest relative error of a swept number as printed (:func:`value_labels`)
LABEL_TOLERANCE = 5e-3


def value_labels(values) -> dict:
    """Each distinct swept value → how summaries and figures print it: numbers with the fewest
    significant digits that keep the values apart and each within :data:`LABEL_TOLERANCE`
    (relative) of its value (2.0 → '2'; linspace(0.1, 0.9, 10)'s 0.18888888888888888 → '0.189'),
    anything else as it is."""
    distinct = list(dict.fromkeys(values))
    numbers = [v for v in distinct if isinstance(v, (int, float)) and not isinstance(v, bool)]
    for digits in range(1, 18):
        labels = {v: f"{v:.{digits}g}" for v in numbers}
        if len(set(labels.values())) == len(labels) and all(
                abs(float(t) - v) <= LABEL_TOLERANCE * abs(v) for v, t in labels.items()):
            break
    return {v: labels[v] if v in labels else str(v) for v in distinct}


def point_rows(point: Point, data: dict, path_states: list[str]) -> list[dict]:
    """The table rows of one finished point (one per interaction model)."""
    head = {"point": point.index, "id": point.id} | {k: cell(v) for k, v in point.values.items()}
    if "error" in data:
        return [head | {"model": "", "status": "failed", "error": data["error"]}]
    head |= game_columns(data)
    if not data["metrics"]:                 # no closed loops (the game did not converge)
        return [head | {"model": "", "status": "ok", "point_time_s": data["timing"]["total_s"],
                        "valid": data.get("valid"),
                        "diagnostics": diagnostic_codes(data.get("diagnostics", []), "")}]
    names = data["scenario"]["state_names"]
    idx = [names.index(s) for s in path_states] if path_states else list(range(len(names)))
    passive = data["models"].get("passive")
    rows = []
    for model, m in data["metrics"].items():
        row = head | {"model": model, "status": "ok"}
        for player, v in m["total_cost"].items():
            row[f"cost.{player}"] = v
        for player, v in m.get("regret", {}).items():
            row[f"regret.{player}"] = v
        for player, e in m["estimates"].items():
            row |= error_columns(player, e)
            for q, c in e.get("components", {}).items():
                row |= error_columns(f"{player}.{q}", c)
                for start, worst, end in zip(c["segment_starts"], c["max_error"], c["end_error"]):
                    row[f"max_error.{player}.{q}" + (f"@t{start}" if start else "")] = worst
                    row[f"end_error.{player}.{q}" + (f"@t{start}" if start else "")] = end
                if "final_std" in c:
                    row[f"final_std.{player}.{q}"] = c["final_std"]
        if passive is not None:
            x, xp = np.asarray(data["models"][model]["x"])[:, idx], np.asarray(passive["x"])[:, idx]
            row["path_deviation"] = float(np.max(np.linalg.norm(x - xp, axis=1)))
        row["action_time_median_ms"] = 1e3 * m["action_time_median_s"]
        row["action_time_p99_ms"] = 1e3 * m["action_time_p99_s"]
        row["solve_time_s"] = m["solve_time_s"]
        row["point_time_s"] = data["timing"]["total_s"]
        row["build_time_s"] = data["timing"].get("build_s")
        row["valid"] = data.get("valid")
        row["diagnostics"] = diagnostic_codes(data.get("diagnostics", []), model)
        rows.append(row | fit_columns(data.get("fits", {}), model))
    return rows


def game_columns(data: dict) -> dict:
    """The game's columns of every row of a point: ``escapes`` (saddle-point escapes taken on the
    way to its equilibrium) and, with several starts, ``equilibria`` (distinct verified
    equilibria found); none for a file written before escapes existed."""
    game = (data.get("solver") or {}).get("game") or {}
    out = {"escapes": len(game["escapes"])} if "escapes" in game else {}
    if "equilibria" in game:
        out["equilibria"] = len(game["equilibria"]["found"])
    return out


def error_columns(name: str, e: dict) -> dict:
    """steps_to_reach.<name>(@t<start>), cumulative_squared_error.<name>, final_error.<name> of
    one estimate's metrics (a player's, or one of its components': <player>.<θ name>)."""
    row = {f"steps_to_reach.{name}" + (f"@t{start}" if start else ""): steps
           for start, steps in zip(e["segment_starts"], e["steps_to_reach"])}
    return row | {f"cumulative_squared_error.{name}": e["cumulative_squared_error"],
                  f"final_error.{name}": e["final_error"]}


def diagnostic_codes(diagnostics: list[dict], model: str) -> str:
    """The codes of a point's warnings and errors that concern ``model`` (or no model: the game),
    each once, ';'-separated (the sweep.csv column ``diagnostics``)."""
    codes = [d["code"] for d in diagnostics if d["level"] != "info" and d["model"] in (None, model)]
    return ";".join(dict.fromkeys(codes))


def fit_columns(fits: dict, model: str) -> dict:
    """The learner fit of this model's run (``fit.models``, or active_inferred's re-plan fit):
    fit.converged and, per parameter, fit.<name>.value/std/error/within_2std (docs/inference.md)."""
    fit = fits.get(model) or fits.get(f"{model}.replan")
    if fit is None:
        return {}
    row = {"fit.converged": fit["converged"], "fit.sigma": json.dumps(fit["sigma"])}
    for name, est in fit["parameters"].items():
        truth = fit["truth"][name]
        row |= {f"fit.{name}.value": est["value"], f"fit.{name}.std": est["std"],
                f"fit.{name}.error": truth["error"], f"fit.{name}.within_2std": truth["within_2std"]}
    return row


def collect(points: list[Point], folder: Path, path_states: list[str]):
    """Rows of every point and the estimate-error series, reading one point file at a time.

    ``series`` holds (the point's swept values as table cells, model, player, t, |θ̂_t − θ*_t|) of
    every model's run (an informed model's estimate is θ* itself: its error is zero); only the
    per-point error vectors are kept (T+1 numbers each), never a point's full results.
    """
    rows, series = [], []
    for p in points:
        path = folder / f"{p.id}.json"
        if not path.is_file():
            path = folder / f"{p.id}.error.json"
        data = json.loads(path.read_text()) if path.is_file() else \
            {"error": "no result (the sweep was interrupted)"}
        _add(rows, series, p, data, path_states)
    return rows, series


def read_folder(folder: Path, path_states: list[str]):
    """(rows, series) as :func:`collect` gives them, of the point files in ``folder`` (each parsed
    once; a point's result file preferred to its error file): the points are the files (each
    records its index, id and swept values), so a folder written by an older version still reads."""
    files: dict[str, Path] = {}
    for path in sorted(Path(folder).glob("*.json")):
        point_id = path.name.removesuffix(".json").removesuffix(".error")
        if point_id not in files or files[point_id].name.endswith(".error.json"):
            files[point_id] = path
    rows, series = [], []
    for path in sorted(files.values(), key=lambda p: int(p.name.split("-")[0])):
        data = json.loads(path.read_text())
        meta = data["sweep"]
        _add(rows, series, Point(meta["index"], meta["values"], {}, str(path), meta["id"]), data,
             path_states)
    return rows, series


def _add(rows: list, series: list, p: Point, data: dict, path_states: list[str]) -> None:
    """The rows and error series of point ``p`` with file content ``data``."""
    rows += point_rows(p, data, path_states)
    cells = {k: cell(v) for k, v in p.values.items()}
    for model, run in data.get("models", {}).items():
        theta = np.asarray(run["theta_true"])
        for player, est in run["estimate"].items():
            err = np.linalg.norm(np.asarray(est["mean"]) - theta, axis=1)
            series.append((cells, model, player, np.asarray(run["t"]), err))


def columns(rows: list[dict]) -> list[str]:
    cols: dict[str, None] = {}
    for r in rows:
        cols.update(dict.fromkeys(r))
    if "error" in cols:
        cols.pop("error")
        cols["error"] = None
    return list(cols)


def write_table(rows: list[dict], path: Path) -> None:
    """sweep.csv: every row, the union of the columns (empty where a row has no value)."""
    text = io.StringIO(newline="")
    w = csv.DictWriter(text, fieldnames=columns(rows), restval="")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if v is None else v) for k, v in r.items()})
    write_text(path, text.getvalue())


def read_table(path: Path, numbers: bool = False) -> list[dict]:
    """The rows of a sweep.csv (cells as text; ``numbers``: numbers parsed, empty cells None)."""
    with Path(path).open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    return [{k: _number(v) for k, v in r.items()} for r in rows] if numbers else rows


def _number(v):
    try:
        return float(v)
    except (TypeError, ValueError):
        return None if v == "" else v


def valid_rows(rows: list[dict]) -> tuple[list[dict], dict]:
    """(the rows of the points whose result is valid, the points left out): a point whose
    self-verification failed (``valid: false``, e.g. not a local Nash equilibrium) enters no
    claim's statistics; ``excluded`` maps each such point to its diagnostic codes over its models
    (';'-separated), which the claim reports (:func:`~intentdemo.studies.claims.exclusion`)."""
    invalid = {int(r["point"]) for r in rows if r.get("valid") in (False, "False")}
    excluded: dict = {p: [] for p in sorted(invalid)}
    for r in rows:
        if int(r["point"]) in invalid:
            excluded[int(r["point"])] += str(r.get("diagnostics") or "").split(";")
    excluded = {p: ";".join(dict.fromkeys(filter(None, codes))) for p, codes in excluded.items()}
    return [r for r in rows if int(r["point"]) not in invalid], excluded
