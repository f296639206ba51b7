"""results.json: every run of an experiment in one documented, tool-neutral format (docs/results.md)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .experiment import ExperimentResult
from .provenance import provenance
from .simulate import Run

def run_to_dict(run: Run, player_names: list[str], uncertain_names: list[str], slices) -> dict:
    return {
        "t": run.t.tolist(),
        "x": run.x.tolist(),
        "u": {name: run.u[:, sl].tolist() for name, sl in zip(player_names, slices)},
        "estimate": {name: {"mean": run.means[:, k, :].tolist(),
                            "cov": None if run.covs is None else run.covs[:, k].tolist()}
                     for k, name in enumerate(uncertain_names)},
        "theta_true": run.theta_true.tolist(),
        "stage_cost": {name: run.stage_cost[:, i].tolist() for i, name in enumerate(player_names)},
        "total_cost": {name: float(run.total_cost[i]) for i, name in enumerate(player_names)},
        "solve_time_s": run.solve_time_s,
        "action_time_s": run.action_time_s.tolist(),
    }


def to_dict(res: ExperimentResult) -> dict:
    sc = res.scenario
    names = [p.name for p in sc.players]
    uncertain = [p.name for p in sc.players if p.uncertain]
    return {
        "scenario": {"name": sc.name, "source": sc.source, "description": sc.description,
                     "state_names": list(sc.state_names), "theta_names": list(sc.theta_names),
                     "players": names, "uncertain_players": uncertain,
                     "controls": {p.name: list(p.control_names) for p in sc.players},
                     "dt": sc.dt, "horizon": sc.horizon, "parameters": sc.parameters},
        "config": json_safe(res.config.to_dict()),
        "provenance": provenance(res.config.to_dict()),
        "models": {m: run_to_dict(r, names, uncertain, sc.control_slices()) for m, r in res.runs.items()},
        "metrics": res.metrics,
        "solver": {"game": {"status": res.game.result.status, "iterations": res.game.result.iterations,
                            "reason": res.game.result.reason},
                   "demonstration": None if res.demonstration is None else
                   {"status": res.demonstration.status, "iterations": res.demonstration.iterations,
                    "cost": res.demonstration.cost, "reason": res.demonstration.reason}},
        "timing": res.timing,
    }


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


def write_json(data: dict, path: Path) -> None:
    """Write JSON atomically (a half-written file never looks like a result)."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=1, allow_nan=False))
    tmp.replace(path)
