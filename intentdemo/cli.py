"""Command line: ``intentdemo run CONFIG [--out DIR] [--set KEY=VALUE ...]``.

CONFIG is a path or the name of a shipped config (``intentdemo configs`` lists them;
``intentdemo init NAME DIR`` copies one to edit); ``--set`` overrides any dotted key of it,
checked like a key in the file (``--set rho2=8 --set noise.seed=3``). ``intentdemo scenarios``
lists the shipped scenarios; ``intentdemo reference`` prints the table of every config key, its
type, default and meaning (the generated part of docs/yaml_reference.md).

``intentdemo sweep CONFIG [--out DIR] [--workers N] [--scheduler ADDRESS] [--strict]`` runs (or
resumes) the sweep of a config with a ``sweep:`` block (docs/sweeps.md); it exits with 4 when it
finished but some points failed or are not valid (the others still run; its last line says how
many and why), with 3 under ``--strict`` if any has warnings, with 1 when it stopped (a lost
cluster, a dead worker: docs/errors.md).

``intentdemo plot DIR [--format png|pdf|svg]`` re-draws the figures of a run folder (its
results.json), a sweep folder (config.yaml and points/), a reproduce report (claims.json, runs/
and its sweep folders) or any folder of such folders from the saved JSON alone, solving nothing.

``intentdemo fit CONFIG --observations RUN.json|RUN.csv [--model NAME] [--out DIR]`` infers the
uncertain players' estimator parameters from an observed interaction (docs/inference.md) and
writes fit.json and fit.png.

Exit codes: 0 success, 2 invalid config or scenario (nothing solved), 1 a solver broke down
(no results.json is written; the error goes to ``error.txt`` in the output folder) or the result
failed its own verification (results.json is written with ``"valid": false``, also for a game that
did not converge, then without closed loops; the errors are printed before the summary), 3 with
``--strict`` when the verification gave warnings (printed after the summary), 4 a sweep finished
with points that failed or are not valid. See :mod:`~intentdemo.experiment.verify`.
130 interrupted, 141 when stdout was closed early (``| head``); any other failure 1. The output
folder is replaced atomically (docs/errors.md).

Logging (:mod:`~intentdemo.io.log`, on stderr): ``-v`` one line per solve, ``-vv`` every solver's
iteration table, ``-q`` errors only (and no summary on stdout); anywhere on the command line.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import logging
import os
import signal
import sys
import threading
import traceback
from pathlib import Path

from .io.errors import ConfigError, IntentDemoError, ScenarioError, SolverError
from .io.log import configure as configure_logging

#: -q / -v / -vv anywhere on the command line: errors only, one line per solve, iteration tables
VERBOSITY = {"-q": -1, "--quiet": -1, "-v": 1, "--verbose": 1, "-vv": 2}
LEVELS = {-1: logging.ERROR, 0: logging.WARNING, 1: logging.INFO, 2: logging.DEBUG}


def _summary(res) -> str:
    names = [p.name for p in res.scenario.players]
    uncertain = [p.name for p in res.scenario.players if p.uncertain]
    head = f"{'model':<16}" + "".join(f"{'cost ' + n:>18}" for n in names) \
        + "".join(f"{'steps→θ* ' + n:>22}" for n in uncertain) + f"{'action median/p99 [ms]':>24}"
    lines = [f"scenario {res.scenario.name}: T = {res.scenario.horizon}, ρ1 = {res.config.rho1}, "
             f"ρ2 = {res.config.rho2}; game {res.timing['game_solve_s'] * 1e3:.1f} ms, "
             f"demonstration {res.timing['demonstration_solve_s'] * 1e3:.1f} ms, "
             f"total {res.timing['total_s']:.2f} s", head if res.metrics else
             "no closed loops: the complete-information game did not converge"]
    for model, m in res.metrics.items():
        row = f"{model:<16}" + "".join(f"{m['total_cost'][n]:>18.6g}" for n in names)
        for n in uncertain:
            steps = ",".join("-" if s is None else str(s) for s in m["estimates"][n]["steps_to_reach"])
            row += f"{steps:>22}"
        timing = f"{m['action_time_median_s'] * 1e3:.4f}/{m['action_time_p99_s'] * 1e3:.4f}"
        lines.append(row + f"{timing:>24}")
    if uncertain:
        lines.append(steps_legend(res.config.metrics.convergence_fraction))
    return "\n".join(lines)


def steps_legend(fraction: float) -> str:
    """The line under the run summary saying what its steps→θ* column means."""
    return (f"steps→θ*: per θ* segment, the steps until ‖θ̂ − θ*‖ ≤ {fraction:g} × its value at the "
            "segment start (\"-\": never; metrics.convergence_fraction)")


def _verdict(diagnostics, strict: bool) -> tuple[int, str, str]:
    """(exit code, text before the summary, text after it) of a result's diagnostics."""
    from .experiment.verify import report_lines, valid
    errors, warnings = report_lines(diagnostics, "error"), report_lines(diagnostics, "warning")
    before = "\n".join(["INVALID RESULT (valid: false):"] + errors) if errors else ""
    after = "\n".join(warnings) if warnings else \
        ("verification: valid, no warnings" if not errors else "")
    code = 1 if not valid(diagnostics) else 3 if strict and warnings else 0
    return code, before, after


def _print_verdict(diagnostics, strict: bool, summary: str) -> int:
    code, before, after = _verdict(diagnostics, strict)
    if before:
        print(before)
    print(summary)
    if after:
        print(after)
    return code


#: where a command writes without --out, said in every --help
DEFAULT_OUT = "runs/<config name> in the current folder, wherever the config file is"


def output_folder(args) -> Path:
    """``--out``, or runs/<config name> in the current folder (:data:`DEFAULT_OUT`)."""
    return Path(args.out or Path("runs") / Path(args.config).stem)


def wrote(args, out: Path, files: list[str]) -> str:
    """The line naming the folder a command wrote and what is in it."""
    return (f"wrote {out}/: {', '.join(files)}"
            + ("" if args.out else " (the default --out: runs/<config name> in the current folder)"))


def _output(args, cfg, solve, save, plot):
    """``solve()``, then ``save(result, folder)`` and ``plot(saved, folder)`` into a temporary
    folder that replaces ``--out`` (:func:`output_folder`) only when complete
    (:func:`~intentdemo.io.output.atomic_folder`); an error or Ctrl-C leaves ``--out`` as it was.
    A SolverError is recorded: the folder then holds config.yaml and error.txt, no results
    (exit 1). Plots that fail after the results are written are recorded the same way, the
    results kept (exit 1)."""
    from .io.output import atomic_folder, write_text
    from .io.results import write_config
    out = output_folder(args)
    failure = result = None
    with atomic_folder(out) as folder:
        write_config(cfg, folder)
        try:
            result = solve()
            saved = save(result, folder)
        except SolverError as exc:
            failure = exc
        else:
            try:
                plot(saved, folder)
            except OSError:
                raise
            except Exception as exc:  # noqa: BLE001 — matplotlib's or a draw hook's: results stay valid
                first = exc                                  # the first error (matplotlib may mask it)
                while first.__context__ is not None:
                    first = first.__context__
                failure = IntentDemoError(f"the plots failed ({type(first).__name__}: {first}); the "
                                          f"results in {out} are complete")
                failure.__cause__ = exc                      # for --debug
        if failure is not None:
            write_text(folder / "error.txt", f"{failure}\n")
    if failure is not None:
        raise failure
    return out, result


def _where(args) -> str:
    """How errors name the config: its name or path, and the ``--set`` overrides when given
    (an error found with the scenario, e.g. a player's name, may come from either)."""
    return " ".join([str(args.config)] + [f"--set {text}" for text in args.set or []])


def _load(args):
    """The config named by ``args.config`` with the ``--set`` overrides applied and checked."""
    from .experiment.config import load_config, parse_assignment
    overrides = dict(parse_assignment(text) for text in args.set or [])
    return load_config(args.config, overrides, origin="--set")


def _in_background(command):
    """``command`` with its problems compiled in the background where neither the config nor
    ``$INTENTDEMO_JIT`` says otherwise and a C compiler is on PATH
    (:data:`~intentdemo.solvers.compiled.BACKGROUND`: a first run does not wait for the
    compiler; the results are the same)."""
    def run(args) -> int:
        from .solvers.compiled import BACKGROUND, compiler_available, set_jit_default
        previous = set_jit_default(BACKGROUND if compiler_available() else False)
        try:
            return command(args)
        finally:
            set_jit_default(previous)
    return run


@_in_background
def cmd_run(args) -> int:
    from .experiment.pipeline import run_experiment
    from .experiment.result import save_figures

    cfg = _load(args)
    if cfg.sweep.active:
        raise ConfigError(f"{args.config}: the config has a 'sweep' block: run it with "
                          f"'intentdemo sweep {args.config}'")
    out, res = _output(args, cfg, lambda: run_experiment(cfg, where=_where(args)),
                       lambda res, folder: res.save_data(folder),
                       lambda saved, folder: save_figures(saved, folder, plots=cfg.plots,
                                                          animate=args.animate))
    code = _print_verdict(res.diagnostics, args.strict, _summary(res))
    plots = sorted(p.name for p in out.glob("*.png")) + sorted(p.name for p in out.glob("*.gif"))
    print(wrote(args, out, ["results.json", "config.yaml"] + ([f"{len(plots)} figures"] if plots else [])))
    return code


@_in_background
def cmd_reproduce(args) -> int:
    from .studies.reproduce import named_checks, reproduce
    out = Path(args.out)
    claims = reproduce(out, quick=args.quick, checks=named_checks(args.only))
    print(f"{sum(c.holds for c in claims)} of {len(claims)} claims hold; report: {out / 'report.md'}")
    return 0


def cmd_sweep(args) -> int:
    from .studies.sweep import DEFAULT_SCHEDULER_TIMEOUT, run_sweep

    if args.scheduler_timeout is not None and not args.scheduler:
        raise ConfigError("--scheduler-timeout applies to a Dask cluster (--scheduler) only")
    timeout = DEFAULT_SCHEDULER_TIMEOUT if args.scheduler_timeout is None else args.scheduler_timeout
    cfg = _load(args)
    out = output_folder(args)
    try:
        report = run_sweep(cfg, out, where=_where(args), workers=args.workers,
                           scheduler=args.scheduler, scheduler_timeout=timeout)
    except KeyboardInterrupt:
        print(f"\ninterrupted: the finished points are in {out / 'points'}; run the same command "
              "again to compute only the missing ones", file=sys.stderr)
        return 130
    print(report.summary)
    print(wrote(args, out, [report.table.name, "summary.txt", "points/"]) + f" in {report.elapsed_s:.1f} s")
    code, last = report.verdict(args.strict)
    print(last, file=sys.stderr if code else sys.stdout)
    return code


def plot_folder(folder: Path, fmt: str = "png") -> list[Path]:
    """Re-draw every figure of ``folder`` from its saved JSON: a run (results.json), a sweep
    (config.yaml and points/), a reproduce report (claims.json: its figures, then its runs and
    sweeps), or any folder holding such folders."""
    if not folder.exists():
        raise ConfigError(f"{folder}: no such folder")
    if not folder.is_dir():
        raise ConfigError(f"{folder}: not a folder (give the folder holding results.json, a "
                          "sweep's points/ or a report's claims.json)")
    written = _plot_tree(folder, fmt)
    if not written and not (folder / "results.json").is_file():
        raise ConfigError(f"{folder}: nothing to plot (no results.json, no sweep points/ with its "
                          "config.yaml, no claims.json, and no sub-folder with any of them)")
    return written


def _plot_tree(folder: Path, fmt: str) -> list[Path]:
    if (folder / "results.json").is_file():
        from .figures.run import plot_run
        from .io.results import load_results
        return plot_run(load_results(folder), folder, fmt)
    if (folder / "points").is_dir() and (folder / "config.yaml").is_file():
        from .studies.sweep import replot_sweep
        return replot_sweep(folder, fmt)
    written = []
    if (folder / "claims.json").is_file():
        from .figures.reproduce import replot
        written += replot(folder, fmt)
    for sub in sorted(p for p in folder.iterdir() if p.is_dir()) if folder.is_dir() else []:
        written += _plot_tree(sub, fmt)
    return written


def cmd_plot(args) -> int:
    written = plot_folder(Path(args.folder), args.format)
    print(f"wrote {len(written)} figures: " + ", ".join(str(p) for p in written) if written else
          f"wrote no figures: {Path(args.folder) / 'results.json'} holds no closed loops (the "
          "game did not converge)")
    return 0


def listing(rows: dict[str, str]) -> str:
    """Names and descriptions in two columns, each description wrapped to the terminal's width
    under its column (the first column as wide as the longest name)."""
    import shutil
    import textwrap
    indent = max(map(len, rows), default=0) + 2
    width = max(indent + 40, shutil.get_terminal_size((100, 24)).columns)
    return "\n".join(textwrap.fill(text, width, initial_indent=name.ljust(indent),
                                   subsequent_indent=" " * indent) for name, text in rows.items())


def cmd_scenarios(args) -> int:
    from .io.catalog import description, first_sentence, shipped_scenarios
    from .model.scenario import scenario_module
    rows = {name: description(path) for name, path in shipped_scenarios().items()}
    for path in args.paths:
        doc = scenario_module(path, where="intentdemo scenarios").__doc__
        rows[path] = first_sentence(doc or "") or "(no description: the file has no docstring)"
    print(listing(rows))
    return 0


def cmd_configs(args) -> int:
    from .io.catalog import description, shipped_configs
    print(listing({name: description(path) for name, path in shipped_configs().items()}))
    return 0


def cmd_reference(args) -> int:
    from .experiment.config import reference_markdown
    print(reference_markdown(), end="")
    return 0


def cmd_init(args) -> int:
    """Copy a shipped config (and with --with-scenario its scenario file) into a folder."""
    import re

    from .io.catalog import shipped_configs, shipped_scenarios
    from .experiment.config import load_config
    configs = shipped_configs()
    if args.name not in configs:
        raise ConfigError(f"intentdemo init: no shipped config '{args.name}' "
                          f"(shipped: {', '.join(configs)})")
    source, folder = configs[args.name], Path(args.dir)
    if folder.exists() and not folder.is_dir():
        raise ConfigError(f"intentdemo init: {folder} exists and is not a folder")
    text = source.read_text(encoding="utf-8")
    copies = {folder / source.name: text}
    if args.with_scenario:
        scenario = load_config(source).scenario
        scenario_file = shipped_scenarios()[scenario]
        copies[folder / scenario_file.name] = scenario_file.read_text(encoding="utf-8")
        copies[folder / source.name] = re.sub(r"(?m)^scenario:\s*\S+", f"scenario: {scenario_file.name}",
                                              text, count=1)
    existing = [str(p) for p in copies if p.exists()]
    if existing and not args.force:
        raise ConfigError(f"intentdemo init: {', '.join(existing)} "
                          f"{'exists' if len(existing) == 1 else 'exist'} (use --force to overwrite)")
    folder.mkdir(parents=True, exist_ok=True)
    for path, content in copies.items():
        path.write_text(content, encoding="utf-8")
        print(f"wrote {path}")
    print(f"run it with: intentdemo run {folder / source.name} (results go to "
          f"runs/{source.stem} in the current folder; --out DIR to choose)")
    return 0


@_in_background
def cmd_compare(args) -> int:
    """iLQR vs the exact NLP: comparison.json (+ comparison.png) in the output folder."""
    from .figures.comparison import plot_comparison
    from .io.results import write_json
    from .studies.compare import comparison_dict, run_comparison, summary

    cfg = _load(args)

    def solve():
        comp = run_comparison(cfg, where=_where(args))
        return comp, comparison_dict(comp)

    def save(result, folder):
        write_json(result[1], folder / "comparison.json")
        return result[0]

    def plot(comp, folder):
        if cfg.plots:
            plot_comparison(comp, folder / "comparison.png")

    out, (comp, data) = _output(args, cfg, solve, save, plot)
    code = _print_verdict(comp.diagnostics, args.strict, summary(comp, data))
    print(wrote(args, out, ["comparison.json", "config.yaml"] + (["comparison.png"] if cfg.plots else [])))
    return code


def fit_summary(fit) -> str:
    """The fitted parameters, σ and what the diagnostics flag, as printed by ``intentdemo fit``."""
    d = fit.diagnostics
    lines = [f"learner fit of {d['steps']} steps: {'converged' if fit.converged else 'NOT converged'} "
             f"({d['status']}, {fit.iterations} Ipopt iterations, {fit.time_s:.2f} s), "
             f"log-likelihood {fit.log_likelihood:.6g}", f"{'parameter':<28}{'value':>14}{'std':>12}"]
    for name, v in fit.parameters.items():
        std = "not determined" if v["std"] is None else f"{v['std']:.3g}"
        lines.append(f"{name:<28}{v['value']:>14.6g}{std:>12}")
    lines.append("action-noise σ: " + ", ".join(
        f"{k} {v:.4g} ({'estimated' if d['sigma_estimated'][k] else 'given'})" for k, v in fit.sigma.items()))
    for key, what in (("unidentifiable", "not determined by the data (Hessian rank "
                       f"{d['hessian_rank']} of {d['raw_parameters']})"),
                      ("std_exceeds_value", "std larger than the value"),
                      ("degenerate", "α ≤ 0 or a singular covariance")):
        if d[key]:
            lines.append(f"warning: {', '.join(d[key])}: {what}")
    exact = fit.reproduced_exactly()
    if exact:
        start = "; 0 Ipopt iterations: the start is the optimum" if fit.iterations == 0 else ""
        lines.append(
            f"note: the config's own learner model reproduces the observed controls of "
            f"{', '.join(exact)} exactly (residual rms {max(exact.values()):.2g}{start}): noise-free "
            "play of this very model, e.g. a run of this config. σ then sits at its floor and the "
            "std says only that the fit is exact; to learn something, fit play with actuation noise "
            "(noise.sigma) or by another learner (learners:).")
    return "\n".join(lines)


@_in_background
def cmd_fit(args) -> int:
    """Learner inference: fit.json (+ fit.png) in the output folder."""
    from .api import fit as fit_learners
    from .io.provenance import provenance
    from .io.results import json_safe, write_json

    cfg = _load(args)
    where = _where(args)

    def solve():
        fit = fit_learners(cfg, args.observations, model=args.model, where=where)
        print(fit_summary(fit))
        if not fit.converged:
            raise SolverError(f"{where}: the learner fit did not converge "
                              f"({fit.diagnostics['status']})\n{fit_summary(fit)}")
        return fit

    def save(fit, folder):
        write_json(json_safe(fit.to_dict() | {"provenance": provenance(cfg.to_dict())}), folder / "fit.json")
        return fit

    def plot(fit, folder):
        if cfg.plots:
            from .figures.fit import plot_fit
            plot_fit(fit, fit.scenario, folder / "fit.png")

    out, fit = _output(args, cfg, solve, save, plot)
    print(wrote(args, out, ["fit.json", "config.yaml"] + (["fit.png"] if cfg.plots else [])))
    return 0


def cmd_bench(args) -> int:
    from .benchmarks import suite
    return suite.run(args)


def _config_arguments(cmd: argparse.ArgumentParser, what: str) -> None:
    cmd.add_argument("config", help=f"{what}: a YAML file or the name of a shipped config "
                     "(intentdemo configs)")
    cmd.add_argument("--set", action="append", metavar="KEY=VALUE",
                     help="override a config key (dotted, YAML value; repeatable), e.g. "
                     "--set rho2=8 --set noise.seed=3")


#: what ``intentdemo --help`` says above and below the commands (plain text, as a terminal shows it)
DESCRIPTION = ("Strategic intent demonstration in general-sum dynamic games: run, sweep, compare "
               "and fit experiment configs, and check the paper's claims.")
EPILOG = """examples:
  intentdemo configs                       list the shipped configs
  intentdemo run h2_lunar_lander           run one by its name (from any folder)
  intentdemo run h2_lunar_lander --set rho2=8 --out runs/h2_rho8
  intentdemo init h2_lunar_lander mine     copy it to edit: intentdemo run mine/h2_lunar_lander.yaml
  intentdemo sweep h1_bimanual_ratio_sweep --workers 2
  intentdemo plot runs/h2_lunar_lander     re-draw a run's figures from its results.json

Without --out a command writes to runs/<config name> in the current folder, wherever the
config file is, and prints the folder.
A config's 'scenario:' may name a Python file, which runs when the config is loaded: run configs
from others only as you would run their code (shipped configs use only shipped scenarios).
exit codes: 0 success, 1 a solver failed or the result is invalid, 2 invalid config or scenario
(nothing solved), 3 warnings under --strict, 130 interrupted. Help of a command: intentdemo CMD -h"""


def parser() -> argparse.ArgumentParser:
    from . import __version__
    ap = argparse.ArgumentParser(prog="intentdemo", description=DESCRIPTION, epilog=EPILOG,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--version", action="version", version=f"intentdemo {__version__}")
    ap.add_argument("--debug", action="store_true",
                    help="print the traceback of an error (for bug reports; accepted anywhere)")
    ap.add_argument("-v", "--verbose", action="count", help="-v: one log line per solve; -vv: "
                    "every solver's iteration table (on stderr; accepted anywhere)")
    ap.add_argument("-q", "--quiet", action="store_true",
                    help="print errors only (accepted anywhere)")
    sub = ap.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run an experiment config")
    _config_arguments(run, "the experiment")
    run.add_argument("--out", help=f"output folder (default {DEFAULT_OUT})")
    run.add_argument("--animate", action="store_true", help="also write animation.gif")
    run.add_argument("--strict", action="store_true", help="exit with 3 if the verification "
                     "gave any warning")
    run.set_defaults(func=cmd_run)
    rep = sub.add_parser("reproduce", help="check every claim of the paper; write a report")
    rep.add_argument("--out", default="runs/reproduce", help="report folder (default runs/reproduce)")
    rep.add_argument("--quick", action="store_true", help="fewer sweep points (< 2 minutes)")
    rep.add_argument("--only", nargs="+", metavar="CHECK", help="run only these checks (h1 h2 h3 "
                     "h4 prop1 prop2 belief_models intents_2d information; the report has their "
                     "claims)")
    rep.set_defaults(func=cmd_reproduce)
    sw = sub.add_parser("sweep", help="run (or resume) the sweep of a config with a 'sweep:' block")
    _config_arguments(sw, "a config with a 'sweep:' block")
    sw.add_argument("--out", help=f"output folder (default {DEFAULT_OUT}); re-running into "
                    "it computes only the points without a result")
    sw.add_argument("--workers", type=int, help="local worker processes (default: the cores)")
    sw.add_argument("--strict", action="store_true", help="exit with 3 if any point's "
                    "verification gave a warning")
    sw.add_argument("--scheduler", help="address of a Dask distributed scheduler to run on "
                    "instead (e.g. tcp://127.0.0.1:8786; needs intentdemo[dask])")
    sw.add_argument("--scheduler-timeout", type=float, metavar="S",
                    help="stop the sweep (finished points kept) when the Dask scheduler, or every "
                    "worker, is out of reach for S seconds (default 60)")
    sw.set_defaults(func=cmd_sweep)
    pl = sub.add_parser("plot", help="re-draw the figures of a run, sweep or reproduce folder "
                        "from its saved JSON (no solve)")
    pl.add_argument("folder", help="a run folder (results.json), a sweep folder (points/), a "
                    "reproduce report (claims.json) or a folder of those")
    pl.add_argument("--format", choices=("png", "pdf", "svg"), default="png",
                    help="figure file format (default png)")
    pl.set_defaults(func=cmd_plot)
    sc = sub.add_parser("scenarios", help="list the shipped scenarios (and any given by path)")
    sc.add_argument("paths", nargs="*", metavar="PATH", help="scenario .py files to describe too")
    sc.set_defaults(func=cmd_scenarios)
    cf = sub.add_parser("configs", help="list the shipped experiment configs")
    cf.set_defaults(func=cmd_configs)
    ref = sub.add_parser("reference", help="print the table of every config key (docs/yaml_reference.md)")
    ref.set_defaults(func=cmd_reference)
    init = sub.add_parser("init", help="copy a shipped config into a folder to edit and run")
    init.add_argument("name", help="a shipped config (intentdemo configs)")
    init.add_argument("dir", help="destination folder (created if needed)")
    init.add_argument("--with-scenario", action="store_true",
                      help="copy its scenario file too, and point the config at the copy")
    init.add_argument("--force", action="store_true", help="overwrite existing files")
    init.set_defaults(func=cmd_init)
    cmp = sub.add_parser("compare", help="iLQR vs the exact NLP on a config's demonstration problem")
    _config_arguments(cmp, "the config (its 'compare' block selects starts and options)")
    cmp.add_argument("--out", help=f"output folder (default {DEFAULT_OUT})")
    cmp.add_argument("--strict", action="store_true", help="exit with 3 if the verification "
                     "gave any warning")
    cmp.set_defaults(func=cmd_compare)
    ft = sub.add_parser("fit", help="infer the learners' estimator parameters from observed play")
    _config_arguments(ft, "the config whose learner model is fitted (its 'fit' block: free "
                      "parameters, σ, steps)")
    ft.add_argument("--observations", required=True, metavar="FILE",
                    help="results.json (a run of it: --model), a RUN block .json, or a .csv with "
                    "columns named by the states and player.control")
    ft.add_argument("--model", help="which run of a results.json to fit (default: active)")
    ft.add_argument("--out", help=f"output folder (default {DEFAULT_OUT})")
    ft.set_defaults(func=cmd_fit)
    bench = sub.add_parser("bench", help="run the benchmark suite (same as python -m intentdemo.benchmarks)")
    from .benchmarks import suite
    suite.add_arguments(bench)
    bench.set_defaults(func=cmd_bench)
    return ap


def main(argv: list[str] | None = None) -> int:
    """Run one command. Errors are one line on stderr, never a traceback (``--debug``, anywhere
    on the command line, adds it for bug reports): exit 2 for an invalid config or scenario,
    1 for a failure, 130 when interrupted (Ctrl-C)."""
    import matplotlib
    matplotlib.use("Agg")               # the command line draws files only (the library selects nothing)
    argv = sys.argv[1:] if argv is None else list(argv)
    debug = "--debug" in argv
    verbosity = sum(VERBOSITY.get(a, 0) for a in argv)
    args = parser().parse_args([a for a in argv if a != "--debug" and a not in VERBOSITY])
    in_main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _terminated) if in_main_thread else None
    level = configure_logging(LEVELS[max(-1, min(2, verbosity))])
    try:
        if verbosity < 0:                   # -q: the command's own summary lines too
            with contextlib.redirect_stdout(io.StringIO()):
                return args.func(args)
        return args.func(args)
    except KeyboardInterrupt:
        _report(debug, "interrupted")
        return 130
    except BrokenPipeError:             # stdout closed early (| head): not an error of the command
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())   # (flushing at exit)
        return 141
    except (ConfigError, ScenarioError) as exc:
        _report(debug, f"error: {exc}")
        return 2
    except IntentDemoError as exc:
        _report(debug, f"error: {exc}")
        return 1
    except Exception as exc:  # noqa: BLE001 — a bug: one line unless --debug
        _report(debug, f"internal error: {type(exc).__name__}: {exc} (this is a bug: please "
                "report it with the output of the same command with --debug)")
        return 1
    finally:
        logging.getLogger("intentdemo").setLevel(level)
        if in_main_thread:
            signal.signal(signal.SIGTERM, previous)


def _terminated(signum, frame):
    """SIGTERM ends a command like Ctrl-C: partial output removed, exit 130."""
    raise KeyboardInterrupt


def _report(debug: bool, message: str) -> None:
    if debug:
        traceback.print_exc()
    print(message, file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
