"""One call each: ``intentdemo.run``, ``intentdemo.compare``, ``intentdemo.sweep``, ``intentdemo.fit``.

``config`` is a shipped config name (``"h2_lunar_lander"``), a path to a YAML file, a mapping with
the YAML's keys or an :class:`~intentdemo.experiment.config.ExperimentConfig`; ``overrides`` are dotted
YAML keys (``rho2=8``, ``**{"noise.seed": 3}``), checked exactly like keys in a file::

    import intentdemo
    res = intentdemo.run("h2_lunar_lander", rho2=8)
    res.runs["active"].x["px"], res.metrics["active"]["total_cost"]["human"]
    res.save("runs/h2")                       # what `intentdemo run h2_lunar_lander` writes
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from .experiment.config import ExperimentConfig, make_config
from .experiment.learners import fit_learners
from .experiment.pipeline import prepare, run_experiment
from .experiment.result import ExperimentResult
from .inference.learner_fit import FitOptions, FitResult
from .inference.observations import as_observations
from .io.errors import ConfigError
from .studies.compare import Comparison, run_comparison
from .studies.sweep import SweepReport, run_sweep


def _config(config, overrides: dict) -> tuple[ExperimentConfig, str]:
    where = str(config) if isinstance(config, (str, Path)) else type(config).__name__
    return make_config(config, overrides), where


def run(config, /, **overrides) -> ExperimentResult:
    """Run every interaction model of ``config`` (what ``intentdemo run`` does, without writing:
    ``.save(DIR)`` writes the same files)."""
    cfg, where = _config(config, overrides)
    if cfg.sweep.active:
        raise ConfigError(f"{where}: the config has a 'sweep' block: run it with intentdemo.sweep")
    return run_experiment(cfg, where)


def compare(config, /, **overrides) -> Comparison:
    """iLQR against the exact NLP on the config's demonstration problem (``intentdemo compare``);
    like :func:`run` it refuses a config with a ``sweep`` block (``sweep={}`` compares the base
    config) and stops before the NLP where a run would be invalid (the pre-checks' errors)."""
    cfg, where = _config(config, overrides)
    return run_comparison(cfg, where)


def sweep(config, /, out, *, workers: int | None = None, scheduler: str | None = None,
          **overrides) -> SweepReport:
    """Run (or resume) the config's sweep into the folder ``out`` (``intentdemo sweep``)."""
    cfg, where = _config(config, overrides)
    return run_sweep(cfg, Path(out), where=where, workers=workers, scheduler=scheduler)


def fit(config, observations, *, model: str | None = None, where: str | None = None,
        setup=None, **fit_settings) -> FitResult:
    """Fit the uncertain players' estimator parameters of ``config`` to ``observations`` (a path to
    RUN.json / results.json / CSV, a RUN block dict, a :class:`~intentdemo.io.runs.Run` or
    :class:`~intentdemo.inference.observations.Observations`; ``model`` chooses the run of a
    results.json), what ``intentdemo fit`` does (docs/inference.md). ``fit_settings`` override
    fields of the config's ``fit`` block (parameters, sigma, steps, …); ``setup`` reuses an
    experiment's prepared game solve (:func:`~intentdemo.experiment.pipeline.prepare`)."""
    where = where or (str(config) if isinstance(config, (str, Path)) else "config")
    if not isinstance(config, ExperimentConfig):
        config = make_config(config, {})
    unknown = set(fit_settings) - {f.name for f in dataclasses.fields(FitOptions)}
    if unknown:
        raise ConfigError(f"fit(): unknown setting '{sorted(unknown)[0]}' "
                          f"(settings: {', '.join(f.name for f in dataclasses.fields(FitOptions))})")
    options = dataclasses.replace(config.fit, **fit_settings)
    setup = setup or prepare(config, where)
    return fit_learners(setup, config, as_observations(observations, setup.scenario, model),
                        options, where)
