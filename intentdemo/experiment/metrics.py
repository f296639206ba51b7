"""Metrics of closed-loop runs: estimate convergence, costs, regret and action times."""

from __future__ import annotations

import numpy as np

from ..io.runs import Run, schedule_segments


def steps_to_reach(error: np.ndarray, fraction: float) -> int | None:
    """Steps until ‖θ̂_t − θ*‖ first falls to ``fraction`` × its value at the segment start."""
    if error[0] == 0:
        return 0
    hits = np.nonzero(error <= fraction * error[0])[0]
    return int(hits[0]) if hits.size else None


def estimate_metrics(run: Run, names: list[str], fraction: float) -> dict:
    """Per uncertain player: steps to reach θ* in every schedule segment, errors (of the norm
    ‖θ̂_t − θ*_t‖); for d ≥ 2 the same of every component |θ̂_a − θ*_a| (``components``), with
    the largest and the last error of each segment and, for Gaussian beliefs, the final
    σ_a = √Σ_aa."""
    out, segments = {}, schedule_segments(run.theta_true)
    thetas = run.labels.thetas
    for k, name in enumerate(names):
        diff = run.means[:, k, :] - run.theta_true
        out[name] = error_metrics(np.linalg.norm(diff, axis=1), segments, fraction)
        if len(thetas) > 1:
            out[name]["components"] = {
                q: error_metrics(np.abs(diff[:, a]), segments, fraction)
                | {"max_error": [float(np.max(np.abs(diff[s:e, a]))) for s, e in segments],
                   "end_error": [float(abs(diff[e - 1, a])) for _, e in segments]}
                | ({} if run.covs is None else {"final_std": float(np.sqrt(max(run.covs[-1, k, a, a], 0.0)))})
                for a, q in enumerate(thetas)}
    return out


def error_metrics(err: np.ndarray, segments: list[tuple[int, int]], fraction: float) -> dict:
    """Steps to reach (per segment), cumulative squared and final error of the errors ``err``."""
    return {"steps_to_reach": [steps_to_reach(err[a:b], fraction) for a, b in segments],
            "segment_starts": [a for a, _ in segments],
            "cumulative_squared_error": float(np.sum(err ** 2)),
            "final_error": float(err[-1])}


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
