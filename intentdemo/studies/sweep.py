"""Parameter sweeps: many ordinary runs of one config, in parallel, resumable, one tidy table.

A config's ``sweep:`` block (:class:`~intentdemo.experiment.config.SweepConfig`) defines the points: the
Cartesian product of ``grid`` values, each optionally combined with ``samples`` seeded uniform
draws. Every point is the base config with those dotted keys set, validated like a config file,
and run by :func:`~intentdemo.experiment.pipeline.run_experiment`. The output folder holds

* ``points/<index>-<hash>.json`` — the point's results.json content plus a ``sweep`` section
  (index, id, swept values), on one line, written atomically by the main process as each point
  finishes, so memory does not grow with the number of points; the hash covers the point's
  whole config, so a changed config never reuses a stale result;
* ``points/<index>-<hash>.error.json`` — a failed point's error (and traceback); the other
  points go on, and a failed point is retried by the next run;
* ``sweep.csv`` — one row per point and interaction model: the swept values and the metrics
  (costs, regret, steps to reach θ*, estimate errors, path deviation from passive, per-action
  time median and p99), the point's ``valid`` flag and the codes of the warnings and errors of
  its verification that concern the row's model (``diagnostics``, ';'-separated, see
  :mod:`~intentdemo.experiment.verify`), and ``summary.txt`` (mean ± std grouped by the first grid key, and
  how many points are invalid or have each diagnostic code);
* ``sweep_estimate_error.png``, ``sweep_metrics.png`` (see :mod:`~intentdemo.figures.sweep`).

Re-running the same sweep into the same folder computes only the points without a result file.
Points run on a local process pool (``workers``, default = cores) or, with ``scheduler``, on an
existing Dask distributed cluster; both give the same numbers (each point is deterministic).
On the local pool, points that leave ``solver.jit`` unset compile in the background when a C
compiler is on PATH (:func:`_local_jit`): every worker runs a map interpreted until it is hot,
then loads it from the disk cache or compiles it beside the points (one worker compiles a
library, the others wait for its file, :mod:`~intentdemo.io.build_cache`) and switches to it;
compiled and uncompiled runs give the same results bit for bit.
"""

from __future__ import annotations

import asyncio
import concurrent.futures as cf
import contextlib
import copy
import dataclasses
import itertools
import json
import logging
import math
import os
import re
import sys
import time
import traceback
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..experiment.config import (ExperimentConfig, SweepConfig, from_dict, load_config, noise_sigma,
                                 set_dotted, theta_schedule, type_hints, validate)
from ..experiment.pipeline import build_scenario, run_experiment
from ..figures.sweep import SWEEP_FIGURES, plot_sweep
from ..io.errors import ConfigError, IntentDemoError
from ..io.output import locked, write_text
from ..io.resources import check_memory
from ..io.results import write_config, write_json
from ..io.sweep_table import (RATIO, Point, collect, columns, make_point, read_folder, value_labels,
                               write_table)
from ..model.scenario import scenario_module
from ..solvers.compiled import BACKGROUND, compiler_available

#: ``intentdemo sweep``'s exit code when it finished but some points failed or are not valid
EXIT_INVALID_POINTS = 4
TIMING_COLUMNS = ("action_time_median_ms", "action_time_p99_ms", "solve_time_s", "point_time_s",
                  "build_time_s")


# -- planning ------------------------------------------------------------------------------------
def _check_key(key: str, where: str) -> None:
    """A sweepable dotted key: a scalar config field, parameters.<name>, noise.sigma.<player>."""
    if key == RATIO:
        return
    cls, parts = ExperimentConfig, key.split(".")
    for k, part in enumerate(parts):
        hints = type_hints(cls)
        if part not in hints or part == "sweep":
            known = [f for f in hints if f != "sweep"]
            raise ConfigError(f"{where}: '{key}' is not a config key ('{part}' is not one of "
                              f"{', '.join(known)})")
        tp, rest = hints[part], parts[k + 1:]
        if dataclasses.is_dataclass(tp):
            cls = tp
            if not rest:
                raise ConfigError(f"{where}: '{key}' is a block; sweep one of its keys "
                                  f"({', '.join(f.name for f in dataclasses.fields(tp))})")
            continue
        if typing.get_origin(tp) is dict and (len(rest) == 1 or len(rest) == 2 and typing.get_origin(
                typing.get_args(tp)[1]) is dict):    # noise.sigma.<player>, learners.<player>.<key>
            return
        if typing.get_origin(tp) in (dict, list) or rest:
            raise ConfigError(f"{where}: '{key}' cannot be swept (sweep a scalar key, "
                              "'parameters.<name>', 'noise.sigma.<player>' or "
                              "'learners.<player>.<parameter>')")
        return


def plan(cfg: ExperimentConfig, where: str) -> list[Point]:
    """Every point of ``cfg.sweep``, each a validated config (ConfigError before any run)."""
    sw: SweepConfig = cfg.sweep
    if not sw.active:
        raise ConfigError(f"{where}: the config has no 'sweep' block (use 'intentdemo run')")
    if bool(sw.samples) != bool(sw.uniform):
        raise ConfigError(f"{where}: keys 'sweep.samples' and 'sweep.uniform' go together "
                          f"(samples = {sw.samples}, {len(sw.uniform)} uniform keys)")
    for key, values in sw.grid.items():
        _check_key(key, f"{where}: key 'sweep.grid.{key}'")
        if not values:
            raise ConfigError(f"{where}: key 'sweep.grid.{key}' has no values")
    bounds = {}
    for key, lohi in sw.uniform.items():
        at = f"{where}: key 'sweep.uniform.{key}'"
        _check_key(key, at)
        if key in sw.grid:
            raise ConfigError(f"{at}: the key is also in sweep.grid")
        try:
            lo, hi = (np.asarray(v, dtype=float) for v in lohi)
        except (TypeError, ValueError):
            raise ConfigError(f"{at}: expected [low, high] (numbers or equal-length lists), "
                              f"got {lohi!r}") from None
        if lo.shape != hi.shape or np.any(lo > hi) or not np.all(np.isfinite([lo, hi])):
            raise ConfigError(f"{at}: need finite low ≤ high of one shape, got {lohi!r}")
        bounds[key] = (lo, hi)
    swept = list(sw.grid) + list(sw.uniform)
    if RATIO in swept and "rho2" in swept:
        raise ConfigError(f"{where}: sweep both 'ratio' and 'rho2': ρ2 = ratio·ρ1 would be set twice")
    scenario = build_scenario(cfg, where)              # player and state names for the checks
    unknown = set(sw.path_states) - set(scenario.state_names)
    if unknown:
        raise ConfigError(f"{where}: key 'sweep.path_states': unknown states {sorted(unknown)} "
                          f"(states: {', '.join(scenario.state_names)})")
    base = cfg.to_dict()
    base["sweep"] = dataclasses.asdict(SweepConfig())
    if cfg.scenario.endswith(".py"):
        base["scenario"] = str(Path(cfg.scenario).resolve())   # workers may run elsewhere
    defaults = scenario_module(cfg.scenario, where=f"{where}: key 'scenario'").PARAMETERS
    scenarios: dict[str, Any] = {}
    draws = [_draw(np.random.default_rng([sw.seed, k]), bounds) for k in range(sw.samples)] or [{}]
    if sw.continuation and not (sw.grid and cfg.solver.game.starts >= 2):
        raise ConfigError(f"{where}: key 'sweep.continuation' starts each point's game from the "
                          "previous point's θ* along the first grid key: it needs a sweep.grid and "
                          f"solver.game.starts ≥ 2 (got starts = {cfg.solver.game.starts})")
    planned = []                              # (values, config mapping, where, θ*₀)
    for combo in itertools.product(*sw.grid.values()):
        for draw in draws:
            values = dict(zip(sw.grid, combo)) | draw
            at = f"{where}: sweep point {len(planned)} ({_label(values)})"
            data = copy.deepcopy(base)
            for key, value in values.items():
                if key == RATIO:
                    continue
                name = key.removeprefix("parameters.")
                element = re.fullmatch(r"(\w+)\[(\d+)\]", name) if name != key else None
                if element:               # parameters.<list>[k]: one entry of a list parameter
                    key, value = parameter_entry(data, defaults, *element.groups(), value, at)
                elif name != key and np.shape(defaults.get(name, 0)) == (1,) and np.ndim(value) == 0:
                    value = [value]
                set_dotted(data, key, value, at)
            if RATIO in values:
                ratio = values[RATIO]
                if isinstance(ratio, bool) or not isinstance(ratio, (int, float)):
                    raise ConfigError(f"{at}: 'ratio' must be a number, got {ratio!r}")
                data["rho2"] = float(ratio) * float(data["rho1"])
            scenario, theta0 = check_point(from_dict(ExperimentConfig, data, at), at, scenarios)
            planned.append((values, data, at, theta0, scenario.numbers()))
    if sw.continuation:
        _continue(planned, list(sw.grid)[0], scenarios)
    return [make_point(k, values, data, at, numbers)
            for k, (values, data, at, _, numbers) in enumerate(planned)]


def _continue(planned: list, first_key: str, scenarios: dict) -> None:
    """``sweep.continuation``: each point's ``solver.game.warm_start_theta`` is the θ*₀ of the
    point before it along ``first_key`` (the same values of every other key); the first value's
    points keep theirs."""
    previous: dict[str, np.ndarray] = {}
    for values, data, at, theta0, _ in planned:
        others = json.dumps({k: v for k, v in values.items() if k != first_key}, sort_keys=True,
                            default=str)
        if others in previous:
            data["solver"]["game"]["warm_start_theta"] = previous[others].tolist()
            check_point(from_dict(ExperimentConfig, data, at), at, scenarios)
        previous[others] = theta0


def parameter_entry(data: dict, defaults: dict, name: str, k: str, value, where: str):
    """(``parameters.<name>``, the point's list) for the swept key ``parameters.<name>[k]``: the
    config's (or the scenario's default) list with entry k set to ``value``."""
    current = data.get("parameters", {}).get(name, defaults.get(name))
    if not isinstance(current, (list, tuple)) or not int(k) < len(current):
        raise ConfigError(f"{where}: key 'parameters.{name}[{k}]': scenario parameter '{name}' is "
                          + (f"not a list (its value: {current!r})" if not isinstance(current, (list, tuple))
                             else f"a list of {len(current)} entries (indices 0..{len(current) - 1})"))
    entries = list(current)
    entries[int(k)] = value
    return f"parameters.{name}", entries


def check_point(cfg: ExperimentConfig, where: str, scenarios: dict) -> tuple[Any, np.ndarray]:
    """Every check a run of ``cfg`` makes before its first solve: the config, the scenario's own
    checks with the point's parameters (``scenarios`` caches one build per parameter set), the
    θ* schedule, the noise players and the memory estimate; (the point's scenario, θ*₀: the θ̄
    of its game)."""
    validate(cfg, where)
    key = json.dumps(cfg.parameters, sort_keys=True, default=str)
    if key not in scenarios:
        scenarios[key] = build_scenario(cfg, where)
    schedule = theta_schedule(cfg, scenarios[key], where)
    noise_sigma(cfg, scenarios[key], where)
    check_memory(cfg, scenarios[key], where)
    return scenarios[key], schedule[0]


def _draw(rng: np.random.Generator, bounds: dict) -> dict:
    """One uniform draw of every key, in key order, from one generator."""
    return {key: np.asarray(rng.uniform(lo, hi)).tolist() for key, (lo, hi) in bounds.items()}


def _label(values: dict) -> str:
    return ", ".join(f"{k}={v}" for k, v in values.items())


# -- one point (runs in a worker) --------------------------------------------------------------------
def run_point(config: dict, where: str, jit=None, numbers=None) -> dict:
    """Run one point; never raises (a failure is returned, so the sweep goes on). ``jit``: how
    to compile where the point leaves ``solver.jit`` unset (False, True or
    :data:`~intentdemo.solvers.compiled.BACKGROUND`; the results are the same); ``numbers``:
    its scenario's, from the plan (:attr:`~intentdemo.io.sweep_table.Point.numbers`)."""
    try:
        cfg = from_dict(ExperimentConfig, config, where)
        validate(cfg, where)
        return {"ok": True, "result": run_experiment(cfg, where, jit=jit,
                                                     numbers=numbers).to_dict()}
    except Exception as exc:  # noqa: BLE001 — any failure of one point is reported, not fatal
        return {"ok": False, "error": f"{type(exc).__name__}: {exc}",
                "traceback": traceback.format_exc()}


# -- executors -------------------------------------------------------------------------------------
DEFAULT_SCHEDULER_TIMEOUT = 60.0  # s: --scheduler-timeout


class ClusterLost(IntentDemoError):
    """The Dask scheduler, or every worker, was unreachable for longer than the timeout."""


class _DaskHealth:
    """Raises ClusterLost once the scheduler (or every worker) has been out of reach for
    ``timeout`` seconds; called about once a second while points are in flight."""

    def __init__(self, client, address: str, timeout: float):
        self.client, self.address, self.timeout, self.since = client, address, timeout, None

    def __call__(self, cancelled: bool = False) -> None:
        """``cancelled``: the cluster dropped a running point, so an unhealthy cluster is lost now."""
        status = self.client.status
        workers = len(self.client.scheduler_info().get("workers", {})) if status == "running" else 0
        if status == "running" and workers:
            self.since = None
            return
        now = time.monotonic()
        self.since = self.since or now
        if cancelled or status in ("closing", "closed") or now - self.since >= self.timeout:
            what = "the scheduler" if status != "running" else "every worker"
            raise ClusterLost(f"lost {what} of the Dask cluster at {self.address} "
                              f"(out of reach for {self.timeout:g} s, --scheduler-timeout)")


def _dask_executor(address: str, timeout: float):
    try:
        from distributed import Client
    except ImportError:
        raise IntentDemoError("--scheduler needs the optional 'distributed' package: "
                              "pip install 'intentdemo[dask]'") from None
    # distributed logs its reconnection attempts with tracebacks, and so does tornado (its event
    # loop: "Exception in callback" of a future cancelled with the lost cluster, under the
    # tornado.application logger that distributed configures): this sweep reports the outcome
    for name in ["distributed", "tornado", *logging.root.manager.loggerDict]:
        if name.split(".")[0] in ("distributed", "tornado"):
            logging.getLogger(name).setLevel(logging.CRITICAL + 1)
    try:
        client = Client(address, timeout=f"{timeout}s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise IntentDemoError(f"cannot connect to the Dask scheduler at {address} within "
                              f"{timeout:g} s (--scheduler-timeout): {exc}") from None
    slots = sum(client.nthreads().values())
    if slots == 0:
        client.close()
        raise IntentDemoError(f"the Dask scheduler at {address} has no workers "
                              "(start one with: dask worker ADDRESS)")
    return client, client.get_executor(), slots, _DaskHealth(client, address, timeout)


def _worker_init(parent: int, plots: bool = False) -> None:
    """A pool worker: Ctrl-C is the main process's to handle, and the worker ends within half a
    second when the main process is gone (even SIGKILLed). It loads what a point (and, with
    ``plots``, a figure) needs now, while the main process plans the sweep: the LAPACK of box-DDP
    and, with ``plots``, matplotlib (which the main process of a sweep never loads)."""
    import signal
    import threading
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)

    def watch():
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()
    import scipy.linalg  # noqa: F401 — box-DDP's LAPACK (else loaded by the first point's solve)
    if plots:
        import matplotlib.pyplot  # noqa: F401 — lazily loaded by the figures otherwise


@contextlib.contextmanager
def _local_pool(slots: int, plots: bool):
    """The local process pool, its workers started at once (loading modules while the sweep is
    planned, :func:`_worker_init`); stopped on any error or interrupt, else shut down at the end."""
    pool = cf.ProcessPoolExecutor(max_workers=slots, initializer=_worker_init,
                                  initargs=(os.getpid(), plots))
    try:
        pool.submit(int)                    # starts the worker processes
        yield pool
    except BaseException:
        _stop_pool(pool)
        raise
    pool.shutdown(wait=True)


def _stop_pool(executor: cf.ProcessPoolExecutor) -> None:
    """Drop the queued points and end the worker processes now (after an interrupt or error)."""
    executor.shutdown(wait=False, cancel_futures=True)
    for proc in list((getattr(executor, "_processes", None) or {}).values()):
        proc.terminate()


def default_workers() -> int:
    """The cores this process may use (its CPU affinity where the OS has one)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


class _Progress:
    """One status line on stderr: done/total, failures, elapsed time and ETA."""

    def __init__(self, total: int, resumed: int, stream=sys.stderr):
        self.total, self.resumed, self.stream = total, resumed, stream
        self.done = self.failed = 0
        self.start = time.perf_counter()
        self.tty = hasattr(stream, "isatty") and stream.isatty()
        self._last_decile = -1

    def update(self, ok: bool) -> None:
        self.done += 1
        self.failed += not ok
        elapsed = time.perf_counter() - self.start
        left = self.total - self.resumed - self.done
        eta = elapsed / self.done * left
        line = (f"sweep: {self.resumed + self.done}/{self.total} points ({self.resumed} resumed, "
                f"{self.failed} failed)  {elapsed:6.1f} s elapsed, ETA {eta:6.1f} s")
        decile = 10 * self.done // max(1, self.total - self.resumed)
        if self.tty:
            self.stream.write("\r" + line + ("\n" if left == 0 else ""))
        elif decile != self._last_decile or left == 0:
            self.stream.write(line + "\n")
        self._last_decile = decile
        self.stream.flush()


def _local_jit():
    """How a local sweep's points that leave ``solver.jit`` unset compile: as
    ``$INTENTDEMO_JIT`` says where set, else in the background
    (:data:`~intentdemo.solvers.compiled.BACKGROUND`) when a C compiler is on PATH (the points'
    results are the same either way)."""
    if "INTENTDEMO_JIT" in os.environ or not compiler_available():
        return None
    return BACKGROUND


def _local_health(cancelled: bool = False) -> None:
    """The local pool needs no watching (a dead worker breaks the pool: BrokenProcessPool)."""


def _execute(points: list[Point], folder: Path, executor, slots: int, progress: _Progress,
             health=_local_health, jit=None) -> None:
    """Submit with a bounded window (2 per slot) and stream each result to disk as it finishes;
    ``health()`` is called about once a second and may stop the sweep (ClusterLost). ``jit``:
    how the points that leave ``solver.jit`` unset compile (:func:`run_point`)."""
    queue, running = iter(points), {}

    def submit_next():
        p = next(queue, None)
        if p is not None:
            running[executor.submit(run_point, p.config, p.where, jit, p.numbers)] = p

    for _ in range(2 * slots):
        submit_next()
    while running:
        finished, _ = cf.wait(running, timeout=1.0, return_when=cf.FIRST_COMPLETED)
        health()
        for fut in finished:
            p = running.pop(fut)
            try:
                out = fut.result()
            except cf.process.BrokenProcessPool:
                raise IntentDemoError("a worker process of the local pool died (killed, or out of "
                                      "memory)") from None
            except (cf.CancelledError, asyncio.CancelledError):
                health(cancelled=True)
                raise IntentDemoError(f"point {p.index} was cancelled by the executor") from None
            except Exception as exc:  # noqa: BLE001 — a lost worker fails this point only
                health()
                out = {"ok": False, "error": f"{type(exc).__name__}: {exc}",
                       "traceback": traceback.format_exc()}
            meta, ok = {"sweep": {"index": p.index, "id": p.id, "values": p.values}}, out["ok"]
            if ok:
                write_json(meta | out["result"], folder / f"{p.id}.json", indent=None)
            else:
                write_json(meta | {"error": out["error"], "traceback": out["traceback"]},
                           folder / f"{p.id}.error.json")
            del out
            progress.update(ok)
            submit_next()


# -- the sweep ---------------------------------------------------------------------------------------
@dataclass
class SweepReport:
    """What a sweep did: how many points, which failed or are not valid, where its table is."""

    points: int                      #: points in the sweep
    computed: int                    #: points computed by this call
    resumed: int                     #: points found finished in the folder (not recomputed)
    failed: list[tuple[int, str]]    #: (point, error) of every failed point
    table: Path                      #: sweep.csv
    summary: str                     #: the text of summary.txt
    elapsed_s: float                 #: wall time of the call
    invalid: list[int] = dataclasses.field(default_factory=list)  #: points with valid: false
    warned: list[int] = dataclasses.field(default_factory=list)   #: valid points with warnings
    #: error code -> the invalid points with it
    invalid_codes: dict = dataclasses.field(default_factory=dict)

    def verdict(self, strict: bool = False) -> tuple[int, str]:
        """(exit code, last line) of ``intentdemo sweep`` (docs/errors.md): 0 every point valid;
        4 the sweep finished but some points failed or are not valid (their results, or errors,
        are in the folder); 3 with ``strict``, some valid points have warnings."""
        if self.failed or self.invalid:
            parts = []
            if self.invalid:
                codes = ", ".join(f"{c}: {len(p)}" for c, p in sorted(self.invalid_codes.items()))
                parts.append(f"{len(self.invalid)} of {self.points} points are not valid"
                             + (f" ({codes})" if codes else ""))
            if self.failed:
                parts.append(f"{len(self.failed)} of {self.points} points failed (points "
                             f"{', '.join(str(p) for p, _ in self.failed)}: see their .error.json)")
            return EXIT_INVALID_POINTS, (f"error: {'; '.join(parts)}; see {self.table.parent / 'summary.txt'} "
                                         f"(exit {EXIT_INVALID_POINTS}: the sweep finished)")
        if strict and self.warned:
            return 3, (f"warning: {len(self.warned)} of {self.points} valid points have warnings; "
                       f"see {self.table.parent / 'summary.txt'} (exit 3: --strict)")
        return 0, f"all {self.points} points are valid"


def run_sweep(cfg: ExperimentConfig, out: Path, *, where: str = "config", workers: int | None = None,
              scheduler: str | None = None, scheduler_timeout: float = DEFAULT_SCHEDULER_TIMEOUT,
              progress_stream=None) -> SweepReport:
    """Run (or resume) the sweep of ``cfg`` into ``out``; see the module docstring. ``out`` is
    locked while the sweep runs (:func:`~intentdemo.io.output.locked`). Interrupted (KeyboardInterrupt)
    or stopped (IntentDemoError: a lost cluster, a dead pool worker), the finished points stay
    and the next run computes the others."""
    t0 = time.perf_counter()
    progress_stream = progress_stream or sys.stderr
    if workers is not None and (workers < 1 or scheduler):
        raise ConfigError(f"--workers must be ≥ 1 and applies to the local pool only "
                          f"(got {workers}{' with --scheduler' if scheduler else ''})")
    if not 0 < scheduler_timeout < math.inf:
        raise ConfigError(f"--scheduler-timeout must be a positive number of seconds, got {scheduler_timeout}")
    slots = workers or default_workers()
    with (contextlib.nullcontext() if scheduler else _local_pool(slots, cfg.plots)) as pool:
        points = plan(cfg, where)
        out = Path(out)
        folder = out / "points"
        with locked(out):
            folder.mkdir(parents=True, exist_ok=True)
            write_config(cfg, out)
            pending = [p for p in points if not _finished(folder, p, progress_stream)]
            for p in pending:
                (folder / f"{p.id}.error.json").unlink(missing_ok=True)
            progress = _Progress(len(points), len(points) - len(pending), progress_stream)
            try:
                if pending and scheduler:
                    client, executor, dask_slots, health = _dask_executor(scheduler, scheduler_timeout)
                    try:
                        _execute(pending, folder, executor, dask_slots, progress, health)
                    finally:
                        with contextlib.suppress(Exception):        # the cluster may be gone
                            executor.shutdown(wait=False)            # cancels what is still queued
                            client.close(timeout=scheduler_timeout)
                elif pending:
                    _execute(pending, folder, pool, slots, progress, jit=_local_jit())
            except IntentDemoError as exc:
                done = sum(_finished(folder, p) for p in points)
                raise IntentDemoError(f"{exc}; the sweep stopped: {done} of {len(points)} points "
                                      f"are finished in {folder}; run the same command again to "
                                      "compute the others") from None
            rows, series = collect(points, folder, cfg.sweep.path_states)
            table = out / "sweep.csv"
            write_table(rows, table)
            summary = summarize(rows, cfg.sweep, len(points), len(pending),
                                time.perf_counter() - t0)
            write_text(out / "summary.txt", summary + "\n")
            if cfg.plots:
                _plot(rows, series, cfg.sweep, out, pool=pool, parts=slots)
    failed = [(r["point"], r["error"]) for r in rows if r["status"] == "failed"]
    ok = [r for r in rows if r["status"] == "ok"]
    invalid = sorted({r["point"] for r in ok if r.get("valid") is False})
    warned = sorted({r["point"] for r in ok if r.get("diagnostics")} - set(invalid))
    return SweepReport(len(points), len(pending), len(points) - len(pending), failed, table,
                       summary, time.perf_counter() - t0, invalid, warned,
                       error_codes(folder, [p for p in points if p.index in set(invalid)]))


def error_codes(folder: Path, points: list[Point]) -> dict[str, list[int]]:
    """{error code: the points among ``points`` with it} from their point files."""
    out: dict[str, list[int]] = {}
    for p in points:
        diagnostics = json.loads((folder / f"{p.id}.json").read_text()).get("diagnostics", [])
        for code in dict.fromkeys(d["code"] for d in diagnostics if d["level"] == "error"):
            out.setdefault(code, []).append(p.index)
    return out


def _plot(rows: list[dict], series, sweep: SweepConfig, out: Path, fmt: str = "png", *,
          pool=None, parts: int = 1) -> list[Path]:
    """Draw the sweep's figures; with a ``pool``, in up to ``parts`` tasks at once, one per
    figure at most (its workers have matplotlib loaded already, :func:`_worker_init`), so this
    process never loads it."""
    if pool is None:
        return plot_sweep(rows, series, sweep, out, fmt)
    parts = min(parts, len(SWEEP_FIGURES))
    tasks = [pool.submit(plot_sweep, rows, series, sweep, out, fmt, k, parts) for k in range(parts)]
    return [path for task in tasks for path in task.result()]


def saved_sweep(out: Path):
    """(rows, series, config) of a sweep folder, solving nothing (:func:`~intentdemo.io.sweep_table.read_folder`)."""
    out = Path(out)
    cfg = load_config(out / "config.yaml")
    rows, series = read_folder(out / "points", cfg.sweep.path_states)
    return rows, series, cfg


def replot_sweep(out: Path, fmt: str = "png") -> list[Path]:
    """Re-draw a sweep's figures from its folder."""
    rows, series, cfg = saved_sweep(out)
    return _plot(rows, series, cfg.sweep, out, fmt)


def _finished(folder: Path, p: Point, warn=None) -> bool:
    """Whether point ``p`` has a valid result file. A file that does not parse or belongs to
    another point (truncated, corrupt) is removed, with a warning on ``warn``, to be recomputed."""
    path = folder / f"{p.id}.json"
    if not path.is_file():
        return False
    try:
        data = json.loads(path.read_text())
        if data["sweep"]["id"] != p.id or not isinstance(data["metrics"], dict):
            raise ValueError("it belongs to another point")
        return True
    except (OSError, ValueError, KeyError, TypeError) as exc:
        if warn is not None:
            warn.write(f"warning: point file {path} is corrupt ({type(exc).__name__}: {exc}); "
                       "computing the point again\n")
            path.unlink(missing_ok=True)
        return False


# -- summary ---------------------------------------------------------------------------------------
def _mean_std(values) -> str:
    """Mean ± std of the defined values; "(k of n)" when only k of the n values are defined."""
    values = list(values)
    v = np.array([x for x in values if x is not None and not (isinstance(x, float) and math.isnan(x))],
                 float)
    of = f" ({v.size} of {len(values)})" if v.size < len(values) else ""
    if v.size == 0:
        return "-" + of
    return (f"{v.mean():.4g}±{v.std():.2g}" if v.size > 1 else f"{v[0]:.4g}") + of


def summarize(rows: list[dict], sweep: SweepConfig, n_points: int, computed: int,
              elapsed_s: float | None = None) -> str:
    """Mean ± std of every metric column per (first grid key, model), failures, and the speed:
    points per second and the time spent building Functions (once per worker and structure:
    points that differ only in numbers outside the Functions reuse them)."""
    key = sweep.group_key
    ok = [r for r in rows if r["status"] == "ok"]
    failed = [r for r in rows if r["status"] == "failed"]
    metric_cols = [c for c in columns(ok) if c.split(".")[0] in
                   ("steps_to_reach", "regret", "path_deviation") or c in TIMING_COLUMNS[:2]
                   or c.startswith("fit.") and c.endswith((".error", ".within_2std"))]
    groups: dict[tuple, list[dict]] = {}
    for r in ok:
        if r["model"]:                       # (a point without closed loops has no metrics)
            groups.setdefault((r.get(key, "") if key else "", r["model"]), []).append(r)
    head = [key or "", "model", "n"] + metric_cols
    table, labels = [head], value_labels(g for g, _ in groups)
    for (g, model), rs in groups.items():
        table.append([labels[g], model, str(len(rs))] + [_mean_std(r.get(c) for r in rs) for c in metric_cols])
    widths = [max(len(row[k]) for row in table) for k in range(len(head))]
    lines = [f"sweep: {n_points} points ({computed} computed now, {n_points - computed} resumed, "
             f"{len(failed)} failed); mean±std over the n points of each group, "
             "\"(k of n)\" where only k of them have a value (e.g. θ* never reached)"]
    lines += ["  ".join(c.rjust(w) for c, w in zip(row, widths)) for row in table]
    for r in failed:
        lines.append(f"point {r['point']} failed: {r['error']}")
    counts: dict[str, set] = {}
    for r in ok:
        for code in filter(None, (r.get("diagnostics") or "").split(";")):
            counts.setdefault(code, set()).add(r["point"])
    invalid = {r["point"] for r in ok if r.get("valid") is False}
    if elapsed_s is not None and computed:
        points = {r["point"]: r.get("build_time_s") or 0.0 for r in ok}
        lines.append(f"speed: {computed} points computed in {elapsed_s:.1f} s "
                     f"({computed / elapsed_s:.2f} points/s); building the Functions took "
                     f"{sum(points.values()):.2f} s in total over the points (one-off per worker "
                     f"and problem structure)")
    lines.append(f"verification: {len(invalid)} invalid points"
                 + "".join(f"; {code}: {len(pts)} points" for code, pts in sorted(counts.items())))
    escapes = {r["point"]: r["escapes"] for r in ok if r.get("escapes")}
    if any("escapes" in r for r in ok):
        lines.append(f"escapes: {len(escapes)} points reached their equilibrium by escaping a "
                     f"saddle point ({sum(escapes.values())} escapes"
                     + (f": points {', '.join(map(str, sorted(escapes)))}" if escapes else "")
                     + "; docs/results.md)")
    found = {r["point"]: r["equilibria"] for r in ok if r.get("equilibria") is not None}
    if found:
        tally = {k: sum(v == k for v in found.values()) for k in sorted(set(found.values()))}
        lines.append("equilibria: " + ", ".join(f"{n} points with {k} distinct verified equilibri"
                                                f"{'um' if k == 1 else 'a'}"
                                                for k, n in tally.items()))
    return "\n".join(lines)
