"""results.json: every run of an experiment in one documented, tool-neutral format (docs/results.md).

:func:`save_data` writes config.yaml and results.json (with the figures,
:meth:`~intentdemo.experiment.result.ExperimentResult.save` writes what ``intentdemo run CONFIG
--out DIR`` writes); :func:`load_results` reads a results.json back as a :class:`Results` whose
runs are the same typed :class:`~.runs.Run` objects (``res.runs["active"].x["px"]``), and
``Results.to_dict()`` is the file's content again.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from .errors import IntentDemoError
from .output import write_file, write_text
from .provenance import FORMAT_VERSION
from .resources import JSON_NUMBER_BYTES
from .runs import Labels, Run


@dataclass
class Results:
    """A results.json as a typed object: ``runs`` (model -> :class:`Run`, named access) and the
    file's other top-level blocks as written (``scenario``, ``config``, ``metrics``, ``solver``,
    ``timing``, … in file order, any block a newer writer adds included)."""

    runs: dict[str, Run]             #: interaction model -> its run
    blocks: dict                     #: every top-level block; "models" stands for ``runs``

    @property
    def scenario(self) -> dict:
        """The ``scenario`` block: names, units, sizes, dt, horizon."""
        return self.blocks["scenario"]

    @property
    def config(self) -> dict:
        """The ``config`` block: the resolved config, every key."""
        return self.blocks["config"]

    @property
    def metrics(self) -> dict:
        """The ``metrics`` block: model -> steps to reach θ*, costs, regret, action times."""
        return self.blocks["metrics"]

    @property
    def valid(self) -> bool | None:
        """The run's own verdict (None in files written before verification existed)."""
        return self.blocks.get("valid")

    @property
    def diagnostics(self) -> list[dict]:
        """The self-verification's findings, one dict each (level, code, message, …)."""
        return self.blocks.get("diagnostics", [])

    def to_dict(self) -> dict:
        """The results.json content (equal to the file it was loaded from)."""
        return {k: ({m: r.to_dict() for m, r in self.runs.items()} if k == "models" else v)
                for k, v in self.blocks.items()}


def load_results(path: str | Path) -> Results:
    """Read a results.json (or the folder holding one) written by ``intentdemo run`` (any format
    up to the current one)."""
    path = Path(path)
    if path.is_dir():
        path = path / "results.json"
    try:
        data = json.loads(path.read_text())
    except OSError as exc:
        raise IntentDemoError(f"cannot read results file {path}: {exc}") from None
    except json.JSONDecodeError as exc:
        raise IntentDemoError(f"{path}: not valid JSON: {exc}") from None
    missing = [k for k in ("scenario", "models") if k not in data]
    if missing:
        raise IntentDemoError(f"{path}: not a results.json (no key '{missing[0]}')")
    # format 1 had a "versions" block where format 2 has "provenance"; the runs are the same
    version = (data.get("provenance") or data.get("versions") or {}).get("format")
    if version not in range(1, FORMAT_VERSION + 1):
        raise IntentDemoError(f"{path}: results format {version}, this intentdemo reads formats "
                              f"1 to {FORMAT_VERSION}")
    if data.get("arrays"):                   # compact storage (save_data)
        try:
            with np.load(path.parent / data["arrays"]) as arrays:
                data["models"] = _from_arrays(data["models"], arrays)
        except (OSError, KeyError, ValueError) as exc:
            raise IntentDemoError(f"{path}: its arrays are in {path.parent / data['arrays']}, which "
                                  f"cannot be read: {exc}") from None
    labels = Labels.from_dict(data["scenario"])
    runs = {m: Run.from_dict(m, r, labels) for m, r in data["models"].items()}
    return Results(runs, data)


def write_config(cfg, out: Path) -> None:
    """config.yaml: the resolved config (every default filled in)."""
    write_text(Path(out) / "config.yaml", yaml.safe_dump(cfg.to_dict(), sort_keys=False))


def save_data(data: dict, runs: dict, config, out: Path) -> Results:
    """config.yaml and results.json (content ``data``, its ``models`` block the runs ``runs``) in
    ``out``; returns what load_results(out) gives. Above ``resources.compact_above_mib`` of
    per-step numbers, the runs' arrays go to results.npz and results.json refers to them
    (docs/results.md)."""
    write_config(config, out)
    arrays: dict[str, np.ndarray] = {}
    models = _to_arrays(data["models"], "models", arrays)
    if sum(a.size for a in arrays.values()) * JSON_NUMBER_BYTES > config.resources.compact_above_mib * 2 ** 20:
        data = data | {"models": models, "arrays": NPZ}
        write_file(out / NPZ, lambda handle: np.savez(handle, **arrays), binary=True)
    write_json(data, out / "results.json")
    return Results(runs, data)           # the figures need no more


NPZ = "results.npz"


def _to_arrays(tree, path: str, arrays: dict):
    """``tree`` (nested mappings) with every rectangular list of numbers moved into ``arrays``
    under its path and replaced by ``{"npz": path}``."""
    if isinstance(tree, dict):
        return {k: _to_arrays(v, f"{path}/{k}", arrays) for k, v in tree.items()}
    if isinstance(tree, list) and tree:
        try:
            array = np.asarray(tree)
        except ValueError:                   # ragged
            return tree
        if array.dtype.kind in "fiu":
            arrays[path] = array
            return {"npz": path}
    return tree


def _from_arrays(tree, arrays):
    """The inverse of :func:`_to_arrays` (``arrays``: the loaded results.npz)."""
    if isinstance(tree, dict):
        if set(tree) == {"npz"}:
            return arrays[tree["npz"]].tolist()
        return {k: _from_arrays(v, arrays) for k, v in tree.items()}
    return tree


def json_safe(v):
    """JSON has no NaN or infinity: NaN → null, ±inf (e.g. an unlimited trust region) → the
    strings "inf"/"-inf"; numpy scalars → Python numbers."""
    if isinstance(v, dict):
        return {k: json_safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [json_safe(x) for x in v]
    if isinstance(v, (float, np.floating)):
        v = float(v)
        return None if np.isnan(v) else ("inf" if v == np.inf else "-inf" if v == -np.inf else v)
    if isinstance(v, np.bool_):
        return bool(v)
    if isinstance(v, np.integer):
        return int(v)
    return v


def write_json(data: dict, path: Path, indent: int | None = 1) -> None:
    """Write JSON atomically (a half-written file never looks like a result); ``indent=None``
    writes it on one line (3× faster to encode: a sweep's point files)."""
    write_text(path, json.dumps(data, indent=indent, allow_nan=False))
