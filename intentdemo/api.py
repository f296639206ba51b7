"""One call each: ``intentdemo.run``, ``intentdemo.compare``, ``intentdemo.sweep``.

``config`` is a shipped config name (``"h2_lunar_lander"``), a path to a YAML file, a mapping with
the YAML's keys or an :class:`~intentdemo.config.ExperimentConfig`; ``overrides`` are dotted
YAML keys (``rho2=8``, ``**{"noise.seed": 3}``), checked exactly like keys in a file::

    import intentdemo
    res = intentdemo.run("h2_lunar_lander", rho2=8)
    res.runs["active"].x["px"], res.metrics["active"]["total_cost"]["human"]
    res.save("runs/h2")                       # what `intentdemo run h2_lunar_lander` writes
"""

from __future__ import annotations

from pathlib import Path

from .studies.compare import Comparison, run_comparison
from .experiment.config import ExperimentConfig, make_config
from .io.errors import ConfigError
from .experiment.pipeline import ExperimentResult, run_experiment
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
    """iLQR against the exact NLP on the config's demonstration problem (``intentdemo compare``)."""
    cfg, where = _config(config, overrides)
    return run_comparison(cfg, where)


def sweep(config, /, out, *, workers: int | None = None, scheduler: str | None = None,
          **overrides) -> SweepReport:
    """Run (or resume) the config's sweep into the folder ``out`` (``intentdemo sweep``)."""
    cfg, where = _config(config, overrides)
    return run_sweep(cfg, Path(out), where=where, workers=workers, scheduler=scheduler)
