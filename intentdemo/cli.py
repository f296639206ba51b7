"""Command line: ``intentdemo run CONFIG [--out DIR]`` (and ``intentdemo scenarios``).

``intentdemo sweep CONFIG [--out DIR] [--workers N] [--scheduler ADDRESS]`` runs (or resumes) the
sweep of a config with a ``sweep:`` block (docs/sweeps.md); it exits with 1 if any point failed
(the others still run).

Exit codes: 0 success, 2 invalid config or scenario (nothing solved), 1 a solver failed
(no results.json is written; the error goes to ``error.txt`` in the output folder).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import yaml

from .errors import ConfigError, IntentDemoError, ScenarioError, SolverError


def _summary(res) -> str:
    names = [p.name for p in res.scenario.players]
    uncertain = [p.name for p in res.scenario.players if p.uncertain]
    head = f"{'model':<10}" + "".join(f"{'cost ' + n:>18}" for n in names) \
        + "".join(f"{'steps→θ* ' + n:>22}" for n in uncertain) + f"{'action median/p99 [ms]':>24}"
    lines = [f"scenario {res.scenario.name}: T = {res.scenario.horizon}, ρ1 = {res.config.rho1}, "
             f"ρ2 = {res.config.rho2}; game {res.timing['game_solve_s'] * 1e3:.1f} ms, "
             f"demonstration {res.timing['demonstration_solve_s'] * 1e3:.1f} ms, "
             f"total {res.timing['total_s']:.2f} s", head]
    for model, m in res.metrics.items():
        row = f"{model:<10}" + "".join(f"{m['total_cost'][n]:>18.6g}" for n in names)
        for n in uncertain:
            steps = ",".join("-" if s is None else str(s) for s in m["estimates"][n]["steps_to_reach"])
            row += f"{steps:>22}"
        timing = f"{m['action_time_median_s'] * 1e3:.4f}/{m['action_time_p99_s'] * 1e3:.4f}"
        lines.append(row + f"{timing:>24}")
    return "\n".join(lines)


def _output_folder(args, result: str) -> Path:
    """The output folder (default runs/<config name>) without stale ``result``/error.txt files."""
    out = Path(args.out or Path("runs") / Path(args.config).stem)
    out.mkdir(parents=True, exist_ok=True)
    for stale in (result, "error.txt"):
        (out / stale).unlink(missing_ok=True)
    return out


def _solve(out: Path, solve, *args, **kwargs):
    """Run ``solve``; a SolverError is recorded in ``out/error.txt`` (and re-raised: exit 1)."""
    try:
        return solve(*args, **kwargs)
    except SolverError as exc:
        (out / "error.txt").write_text(f"{exc}\n")
        raise


def cmd_run(args) -> int:
    from .config import load_config
    from .experiment import run_experiment
    from .results import to_dict, write_json

    cfg = load_config(args.config)
    if cfg.sweep.active:
        raise ConfigError(f"{args.config}: the config has a 'sweep' block: run it with "
                          f"'intentdemo sweep {args.config}'")
    out = _output_folder(args, "results.json")
    (out / "config.yaml").write_text(yaml.safe_dump(cfg.to_dict(), sort_keys=False))
    res = _solve(out, run_experiment, cfg, where=str(args.config))
    write_json(to_dict(res), out / "results.json")
    if cfg.plots:
        from .plots import plot_experiment
        plot_experiment(res, out)
    if args.animate:
        from .animate import animate
        animate(res, out / "animation.gif")
    print(_summary(res))
    print(f"wrote {out / 'results.json'}" + (" and plots" if cfg.plots else ""))
    return 0


def cmd_reproduce(args) -> int:
    from .reproduce import reproduce
    out = Path(args.out)
    claims = reproduce(out, quick=args.quick)
    print(f"{sum(c.holds for c in claims)} of {len(claims)} claims hold; report: {out / 'report.md'}")
    return 0


def cmd_sweep(args) -> int:
    from .config import load_config
    from .sweep import run_sweep

    cfg = load_config(args.config)
    out = Path(args.out or Path("runs") / Path(args.config).stem)
    try:
        report = run_sweep(cfg, out, where=str(args.config), workers=args.workers,
                           scheduler=args.scheduler)
    except KeyboardInterrupt:
        print(f"\ninterrupted: the finished points are in {out / 'points'}; run the same command "
              "again to compute only the missing ones", file=sys.stderr)
        return 130
    print(report.summary)
    print(f"wrote {report.table} and {out / 'points'}/ in {report.elapsed_s:.1f} s")
    return 1 if report.failed else 0


def cmd_scenarios(args) -> int:
    from .scenario import available_scenarios, scenario_module
    for name in available_scenarios():
        doc = (scenario_module(name).__doc__ or "").strip().split("\n")[0]
        print(f"{name:<24} {doc}")
    return 0


def cmd_compare(args) -> int:
    """iLQR vs the exact NLP: comparison.json (+ comparison.png) in the output folder."""
    from .compare import comparison_dict, plot_comparison, run_comparison, summary
    from .config import load_config
    from .results import write_json

    cfg = load_config(args.config)
    out = _output_folder(args, "comparison.json")
    comp = _solve(out, run_comparison, cfg, where=str(args.config))
    data = comparison_dict(comp)
    write_json(data, out / "comparison.json")
    if cfg.plots:
        plot_comparison(comp, out / "comparison.png")
    print(summary(comp, data))
    print(f"wrote {out / 'comparison.json'}" + (" and comparison.png" if cfg.plots else ""))
    return 0


def _benchmarks():
    """The benchmark suite of the source checkout (benchmarks/, beside the package)."""
    try:
        from benchmarks import suite
    except ImportError:
        sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
        from benchmarks import suite
    return suite


def cmd_bench(args) -> int:
    return _benchmarks().run(args)


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="intentdemo", description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run an experiment config")
    run.add_argument("config", help="YAML config file")
    run.add_argument("--out", help="output folder (default runs/<config name>)")
    run.add_argument("--animate", action="store_true", help="also write animation.gif")
    run.set_defaults(func=cmd_run)
    rep = sub.add_parser("reproduce", help="check every claim of the paper; write a report")
    rep.add_argument("--out", default="runs/reproduce", help="report folder (default runs/reproduce)")
    rep.add_argument("--quick", action="store_true", help="fewer sweep points (< 2 minutes)")
    rep.set_defaults(func=cmd_reproduce)
    sw = sub.add_parser("sweep", help="run (or resume) the sweep of a config with a 'sweep:' block")
    sw.add_argument("config", help="YAML config file with a 'sweep:' block")
    sw.add_argument("--out", help="output folder (default runs/<config name>); re-running into "
                    "it computes only the points without a result")
    sw.add_argument("--workers", type=int, help="local worker processes (default: the cores)")
    sw.add_argument("--scheduler", help="address of a Dask distributed scheduler to run on "
                    "instead (e.g. tcp://127.0.0.1:8786; needs intentdemo[dask])")
    sw.set_defaults(func=cmd_sweep)
    sc = sub.add_parser("scenarios", help="list the scenarios in scenarios/")
    sc.set_defaults(func=cmd_scenarios)
    cmp = sub.add_parser("compare", help="iLQR vs the exact NLP on a config's demonstration problem")
    cmp.add_argument("config", help="YAML config file (its 'compare' block selects starts and options)")
    cmp.add_argument("--out", help="output folder (default runs/<config name>)")
    cmp.set_defaults(func=cmd_compare)
    bench = sub.add_parser("bench", help="run the benchmark suite (same as python -m benchmarks)")
    _benchmarks().add_arguments(bench)
    bench.set_defaults(func=cmd_bench)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        return args.func(args)
    except (ConfigError, ScenarioError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except IntentDemoError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
