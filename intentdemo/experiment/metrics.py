"""Metrics of closed-loop runs: estimate convergence, costs, regret and action times."""

from __future__ import annotations

import numpy as np

from .simulate import Run


def schedule_segments(theta_true: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) step ranges on which θ*_t is constant."""
    theta = np.asarray(theta_true).reshape(len(theta_true), -1)
    changes = [0] + (np.flatnonzero(np.any(theta[1:] != theta[:-1], axis=1)) + 1).tolist() \
        + [len(theta_true)]
    return list(zip(changes[:-1], changes[1:]))


def steps_to_reach(error: np.ndarray, fraction: float) -> int | None:
    """Steps until ‖θ̂_t − θ*‖ first falls to ``fraction`` × its value at the segment start."""
    if error[0] == 0:
        return 0
    hits = np.nonzero(error <= fraction * error[0])[0]
    return int(hits[0]) if hits.size else None


def estimate_metrics(run: Run, names: list[str], fraction: float) -> dict:
    """Per uncertain player: steps to reach θ* in every schedule segment, errors."""
    out, segments = {}, schedule_segments(run.theta_true)
    for k, name in enumerate(names):
        err = np.linalg.norm(run.means[:, k, :] - run.theta_true, axis=1)
        out[name] = {
            "steps_to_reach": [steps_to_reach(err[a:b], fraction) for a, b in segments],
            "segment_starts": [a for a, _ in segments],
            "cumulative_squared_error": float(np.sum(err ** 2)),
            "final_error": float(err[-1]),
        }
    return out


def run_metrics(runs: dict[str, Run], player_names: list[str], uncertain_names: list[str],
                fraction: float) -> dict:
    """Metrics for every model; regret against ``complete`` where that model was run."""
    out = {}
    for model, run in runs.items():
        m = {"total_cost": dict(zip(player_names, run.total_cost.tolist())),
             "estimates": estimate_metrics(run, uncertain_names, fraction),
             "action_time_median_s": float(np.median(run.action_time_s)),
             "action_time_p99_s": float(np.percentile(run.action_time_s, 99)),
             "solve_time_s": run.solve_time_s}
        if "complete" in runs:
            regret = run.total_cost - runs["complete"].total_cost
            m["regret"] = dict(zip(player_names, regret.tolist()))
        out[model] = m
    return out
