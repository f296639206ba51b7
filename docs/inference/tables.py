"""The tables of docs/inference.md from the sweep folders (sweep.csv) of its configs.

    python docs/inference/tables.py validation runs/val_lander runs/val_bimanual runs/val_furniture
    python docs/inference/tables.py mismatch runs/mis_h2 runs/mis_h1
"""

import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from intentdemo.studies.sweep import read_table


def _num(v):
    try:
        return float(v)
    except (TypeError, ValueError):
        return None


def validation(folder: Path) -> str:
    rows = [r for r in read_table(folder / "sweep.csv") if r["status"] == "ok"]
    noise_key = next(k for k in rows[0] if k.startswith("noise.sigma."))
    params = sorted({k[4:-6] for k in rows[0] if k.startswith("fit.") and k.endswith(".value")})
    out = [f"| σ ({noise_key[12:]}) | model | parameter | truth | mean abs. error | rel. error | "
           "median std | ±2σ coverage | not converged |", "|---|---|---|---|---|---|---|---|---|"]
    groups = defaultdict(list)
    for r in rows:
        if r.get("fit.converged", "") != "":
            groups[(r[noise_key], r["model"])].append(r)
    for (sigma, model), rs in groups.items():
        for p in params:
            err = np.array([_num(r[f"fit.{p}.error"]) for r in rs], float)
            truth = _num(rs[0][f"fit.{p}.value"]) - err[0]
            std = np.array([np.nan if _num(r[f"fit.{p}.std"]) is None else _num(r[f"fit.{p}.std"])
                            for r in rs])
            covered = [r[f"fit.{p}.within_2std"] == "True" for r in rs]
            bad = sum(r["fit.converged"] != "True" for r in rs)
            rel = np.mean(np.abs(err)) / abs(truth) if truth else np.nan
            out.append(f"| {sigma} | {model} | {p} | {truth:.4g} | {np.mean(np.abs(err)):.3g} | "
                       f"{rel:.2%} | {np.nanmedian(std):.3g} | {np.mean(covered):.0%} "
                       f"({sum(covered)}/{len(rs)}) | {bad} |")
    return "\n".join(out)


def mismatch(folder: Path) -> str:
    rows = [r for r in read_table(folder / "sweep.csv") if r["status"] == "ok"]
    key = next(k for k in rows[0] if k.startswith("learners."))
    player = key.split(".")[1]
    steps = [k for k in rows[0] if k.startswith(f"steps_to_reach.{player}")]
    certain = next(k for k in rows[0] if k.startswith("cost.") and k != f"cost.{player}")
    head = ["true learner", "model"] + [s.replace(f"steps_to_reach.{player}", "steps to θ*") for s in steps] \
        + [f"player 1's cost ({certain[5:]})", "Σ‖θ̂ − θ*‖²", "fitted α (replan)"]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    groups = defaultdict(list)
    for r in rows:
        groups[(r[key], r["model"])].append(r)

    def ms(values):
        v = np.array([x for x in values if x is not None], float)
        if v.size == 0:
            return "never"
        return f"{v.mean():.3g} ± {v.std():.2g}" + ("" if v.size == len(values) else f" ({v.size}/{len(values)})")

    for (learner, model), rs in groups.items():
        cells = [learner.replace('"', ""), model] + [ms([_num(r[s]) for r in rs]) for s in steps]
        cells += [ms([_num(r[certain]) for r in rs]),
                  ms([_num(r[f"cumulative_squared_error.{player}"]) for r in rs])]
        fitted = [_num(r.get(f"fit.{player}.step.value")) for r in rs]
        cells.append(ms(fitted) if any(v is not None for v in fitted) else "")
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out)


if __name__ == "__main__":
    kind, folders = sys.argv[1], sys.argv[2:]
    for f in folders:
        print(f"### {f}\n")
        print((validation if kind == "validation" else mismatch)(Path(f)))
        print()
