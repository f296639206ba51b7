"""YAML experiment configs: typed dataclasses, one docstring comment per key, strict validation.

Every key of a config file maps to a field below (nested blocks to nested dataclasses); an
unknown key, a wrong type, a number outside the key's range (:data:`RANGES`) or a wrong
dimension stops the run before any solve with a message naming the file and the dotted key.
The file must be UTF-8 text; a key written twice in one mapping is an error naming both lines;
a number in exponent form (``1e7``, ``2.5E-3``; plain YAML 1.1 reads these as strings) is a number.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import inspect
import json
import re
import types
import typing
from contextvars import ContextVar
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..games.equilibrium import GameOptions, check_penalties
from ..inference.learner_fit import FitOptions
from ..io.catalog import resolve_config
from ..io.errors import ConfigError
from ..model.interaction import MODELS
from ..solvers.augmented_lagrangian import ConstrainedILQROptions
from ..solvers.compiled import BACKGROUND, jit_default
from ..solvers.nlp import CLOSED_LOOP, STARTS, NLPOptions, check_options
from .demonstration import DEMONSTRATION_METHODS


#: The allowed values of every numeric key (list items and mapping values included), as an
#: interval: ``[`` / ``]`` include the end, ``(`` / ``)`` exclude it, so ``inf`` is accepted only
#: where the interval closes on it (``(0, inf]``). NaN is never accepted.
RANGES = {
    "rho1": "[0, inf)", "rho2": "[0, inf)",
    "theta_schedule[].t": "[0, inf)", "theta_schedule[].theta": "(-inf, inf)",
    "noise.sigma": "[0, inf)", "noise.seed": "[0, inf)",
    "solver.game.max_iterations": "[1, inf)", "solver.game.tolerance": "(0, inf)",
    "solver.game.initial_step": "(0, 1]", "solver.game.step_decrease": "(0, 1)",
    "solver.game.max_backtracking": "[0, inf)", "solver.game.trust_region": "(0, inf]",
    "solver.game.state_regularization": "[0, inf)", "solver.game.control_regularization": "[0, inf)",
    "solver.game.grid_nodes": "[2, inf)", "solver.game.grid_sigmas": "(0, inf)",
    "solver.game.grid_tolerance": "[0, 1)", "solver.game.grid_max_nodes": "[1, inf)",
    "solver.game.damping": "(0, 1)", "solver.game.min_initial_step": "(0, 1]",
    "solver.game.escape_attempts": "[0, inf)", "solver.game.starts": "[1, inf)",
    "solver.game.warm_start_theta": "(-inf, inf)", "solver.game.perturbation_scale": "(0, inf)",
    "solver.game.perturbation_seed": "[0, inf)",
    "solver.demonstration.max_iterations": "[1, inf)", "solver.demonstration.tolerance": "(0, inf)",
    "solver.demonstration.step_tolerance": "(0, inf)", "solver.demonstration.max_backtracking": "[0, inf)",
    "solver.demonstration.regularization": "[0, inf)",
    "solver.demonstration.regularization_max": "(0, inf)",
    **{f"solver.{block}.{key}": interval for block in ("game", "demonstration")
       for key, interval in (("constraint_tolerance", "(0, inf)"),
                             ("max_outer_iterations", "[1, inf)"), ("initial_penalty", "(0, inf)"),
                             ("penalty_scaling", "(1, inf)"), ("penalty_max", "(0, inf)"),
                             ("sufficient_decrease", "(0, 1)"))},
    "solver.nlp.tolerance": "(0, inf)", "solver.nlp.constraint_tolerance": "(0, inf)",
    "solver.nlp.max_iterations": "[1, inf)", "solver.nlp.warm_mu_init": "(0, inf)",
    "solver.nlp.warm_bound_push": "(0, 0.5]", "solver.nlp.warm_mult_bound_push": "(0, inf)",
    "solver.nlp.print_level": "[0, 12]",
    "metrics.convergence_fraction": "(0, 1)",
    "sweep.samples": "[0, inf)", "sweep.seed": "[0, inf)",
    "fit.sigma": "(0, inf)", "fit.steps": "[0, inf)", "fit.tolerance": "(0, inf)",
    "fit.max_iterations": "[1, inf)", "fit.rank_tolerance": "(0, 1)", "fit.replan_at": "[0, inf)",
    "compare.perturbations": "[0, inf)", "compare.perturbation_scale": "(0, inf)", "compare.seed": "[0, inf)",
    "resources.max_memory_gib": "(0, inf]", "resources.compact_above_mib": "[0, inf]",
}


def in_range(value: float, interval: str) -> bool:
    """Whether ``value`` lies in ``interval`` (written like ``(0, 1]``, ends may be ±inf)."""
    m = re.fullmatch(r"([\[(])\s*([^,]+),\s*([^\])]+)([\])])", interval)
    lo, hi = float(m.group(2)), float(m.group(3))
    if np.isnan(value):
        return False
    return (lo < value or (m.group(1) == "[" and value == lo)) and \
        (value < hi or (m.group(4) == "]" and value == hi))


class _Refused(yaml.YAMLError):
    """A document the rules of :class:`_Loader` refuse (the message names the line)."""


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader, refusing duplicate keys and recursive aliases and reading ``1e7``
    as a number."""

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            node = self.anchors.get(event.anchor)
            if isinstance(node, yaml.CollectionNode) and node.end_mark is None:   # still open
                raise _Refused(f"line {event.start_mark.line + 1}: the alias *{event.anchor} "
                               f"refers to the block it is inside (&{event.anchor}, line "
                               f"{node.start_mark.line + 1}): a recursive structure is no "
                               "config value")
        return super().compose_node(parent, index)

    def construct_mapping(self, node, deep=False):
        seen = {}
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = self.construct_object(key_node, deep=True)
            line = key_node.start_mark.line + 1
            if isinstance(key, typing.Hashable) and key in seen:
                raise _Refused(f"line {line}: key '{key}' is given twice "
                               f"(lines {seen[key]} and {line}); give it once")
            seen[key] = line
        return super().construct_mapping(node, deep)


_Loader.add_implicit_resolver("tag:yaml.org,2002:float",
                              re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
                              list("-+0123456789."))


def parse_yaml(text: str, where: str) -> Any:
    """The YAML document ``text`` with the rules above (``where`` names it in errors)."""
    try:
        return yaml.load(text, Loader=_Loader)
    except _Refused as exc:
        raise ConfigError(f"{where}, {exc}") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{where}: not valid YAML: {exc}") from None


def read_yaml(path: Path) -> Any:
    """The YAML document in ``path`` (UTF-8), with the rules above; ConfigError naming the file."""
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the config file: {exc.strerror}") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise ConfigError(f"{path}, line {line}: not UTF-8 text (byte 0x{raw[exc.start]:02x}); "
                          "save the file as UTF-8") from None
    return parse_yaml(text, str(path))


@dataclass
class ScheduleEntry:
    """θ* from step ``t`` on (piecewise-constant schedule). ``t`` is a step index, like every t
    of a config, results.json and the messages; the figures' time axes are in seconds, t·dt."""

    t: int = 0                       #: first step index t at which this θ* holds (a step, not seconds: at time t·dt; the figures label a switch with both, e.g. "step 20 (4 s)")
    theta: list[float] = field(default_factory=list)  #: θ* value (length d)


@dataclass
class NoiseConfig:
    """Gaussian actuation noise added to each player's executed controls."""

    sigma: dict[str, float] = field(default_factory=dict)  #: player name -> σ (default 0)
    seed: int = 0                    #: seed of the noise generator (same for every model)


@dataclass
class SolverConfig:
    game: GameOptions = field(default_factory=GameOptions)  #: iLQGames (LQ: exact), its augmented-Lagrangian outer loop under hard constraints (docs/constraints.md), θ-gain and policy family
    demonstration: ConstrainedILQROptions = field(default_factory=ConstrainedILQROptions)  #: LQR / iLQR of player 1 (its augmented-Lagrangian outer loop under hard constraints)
    demonstration_method: str = "ilqr"  #: teaching law of the teaching models: ilqr (iLQR's law), nlp (Ipopt warm-started from iLQR, TV-LQR about its plan), nlp_receding (NLP re-solved at every step) or another registered DemonstrationMethod
    nlp: NLPOptions = field(default_factory=NLPOptions)  #: Ipopt settings (demonstration_method nlp*, and intentdemo compare)
    jit: bool | None = None          #: compile the solvers' CasADi Functions to C (gcc, cached on disk; the same results bit for bit): true (before their first call) or false; unset (null): INTENTDEMO_JIT where set (0, 1 or background), else the commands (run, reproduce, a sweep on the local pool, …) compile in the background when a C compiler is on PATH, each Function interpreted until it is used enough (docs/performance.md)
    fast_math: bool = False          #: with jit: compile with fused multiply-adds (faster; the last digits differ from the default's, loosely converged solves by more)


@dataclass
class MetricsConfig:
    convergence_fraction: float = 0.05  #: estimate "reached" θ* when |θ̂ − θ*| ≤ this × initial error


@dataclass
class SweepConfig:
    """A parameter sweep (``intentdemo sweep``): each point is this config with dotted keys set.

    A key is any scalar config key in dotted form (``rho2``, ``noise.seed``, ``metrics.convergence_fraction``),
    a scenario parameter ``parameters.<name>``, a noise level ``noise.sigma.<player>``, or ``ratio``,
    which sets ρ2 = ratio·ρ1 of the point. A scalar given for a one-element list parameter
    (e.g. ``parameters.theta: [0.1, 0.2]``) is wrapped. The first grid key is the one the summary
    and the aggregate plots group by.
    """

    grid: dict[str, list[Any]] = field(default_factory=dict)  #: dotted key -> values; the points are the Cartesian product (in key order)
    samples: int = 0                 #: random draws per grid point from ``uniform`` (0: the grid only)
    seed: int = 0                    #: seed of the random draws (draw k is the same at every grid point)
    uniform: dict[str, list[Any]] = field(default_factory=dict)  #: dotted key -> [low, high] drawn uniformly (element-wise for list values)
    path_states: list[str] = field(default_factory=list)  #: states whose max distance to the passive run is tabulated as path_deviation (default: all)
    continuation: bool = False       #: with solver.game.starts ≥ 2: each point's game also starts from the equilibrium at the θ* of the point before it along the first grid key (its solver.game.warm_start_theta; e.g. selection: closest_to_warm_start for equilibria continuous in θ*)

    @property
    def active(self) -> bool:
        return bool(self.grid or self.samples or self.uniform)

    @property
    def group_key(self) -> str | None:
        """The first grid key (what the summary and the aggregate plots group by); None without a grid."""
        return next(iter(self.grid), None)


@dataclass
class CompareConfig:
    """``intentdemo compare``: iLQR against the exact multiple-shooting NLP of the same problem."""

    starts: list[str] = field(default_factory=lambda: ["cold", "warm_primal", "warm_primal_dual", "passive", "perturbed"])  #: NLP starts: cold (zero controls), warm_primal (iLQR trajectory), warm_primal_dual (+ duals from iLQR's costates), passive (the passive model's u¹ = π¹(x; θ*) rolled out), perturbed (``perturbations`` seeded random perturbations of iLQR's controls)
    perturbations: int = 3           #: number of ``perturbed`` starts
    perturbation_scale: float = 1.0  #: σ of each perturbation, relative to the RMS of iLQR's u¹ per control component
    seed: int = 0                    #: seed of the perturbations
    closed_loop: list[str] = field(default_factory=lambda: ["tvlqr", "receding"])  #: closed-loop uses of the NLP plan: tvlqr (plan + LQR feedback), receding (shrinking-horizon re-solves)


@dataclass
class ResourcesConfig:
    """Limits checked before anything is built, and the storage of large runs (docs/errors.md)."""

    max_memory_gib: float = 4.0      #: refuse a run whose estimated memory (intentdemo.io.resources) exceeds this many GiB (.inf: no limit)
    compact_above_mib: float = 64.0  #: above this many MiB of per-step numbers (as JSON text), results.json refers to arrays in results.npz (.inf: always JSON)


@dataclass
class ExperimentConfig:
    """One experiment: a scenario, player 1's weights, the models to run and their settings."""

    scenario: str = ""               #: scenario: a shipped name (intentdemo scenarios: always the installed package's file, never one in the current folder) or a path to a .py file, which runs when the config is loaded (relative: beside the config file; in a --set override, in the current folder)
    parameters: dict[str, Any] = field(default_factory=dict)  #: overrides of the scenario's PARAMETERS
    rho1: float = 1.0                #: ρ1, weight of player 1's task cost
    rho2: float = 0.0                #: ρ2, weight of the demonstration cost Σⱼ‖θ̂ʲ − θ*‖²
    models: list[str] = field(default_factory=lambda: ["active", "passive", "complete"])  #: interaction models registered in intentdemo.model.interaction: active, passive, complete; with a learner model to compare also active_oracle (the demonstrator knows the learners' true model) and active_inferred (fits it after fit.replan_at steps, then re-plans); docs/inference.md
    learners: dict[str, dict[str, Any]] = field(default_factory=dict)  #: the simulated learners' true estimator parameters where they differ from the demonstrator's model: player -> {step, initial} (gradient MLE) or {prior_mean, prior_cov, noise_cov} (Gaussian)
    theta_schedule: list[ScheduleEntry] = field(default_factory=list)  #: θ* over time (default: constant scenario θ*)
    noise: NoiseConfig = field(default_factory=NoiseConfig)  #: actuation noise
    solver: SolverConfig = field(default_factory=SolverConfig)  #: solver options
    metrics: MetricsConfig = field(default_factory=MetricsConfig)  #: metric settings
    plots: bool = True               #: write PNG plots
    sweep: SweepConfig = field(default_factory=SweepConfig)  #: parameter sweep (run with ``intentdemo sweep``)
    compare: CompareConfig = field(default_factory=CompareConfig)  #: iLQR vs NLP comparison (run with ``intentdemo compare``)
    fit: FitOptions = field(default_factory=FitOptions)  #: learner inference from observed play (``intentdemo fit``, docs/inference.md)
    resources: ResourcesConfig = field(default_factory=ResourcesConfig)  #: memory limit and compact storage of large runs

    def __post_init__(self):
        """Check the settings exactly as a YAML file's (types, then values), naming the key:
        ``ExperimentConfig(rho2=-1)`` raises like ``rho2: -1`` in a file does."""
        where = _SOURCE.get()
        if not _CONVERTED.get():             # (from_dict has converted every field already)
            hints = type_hints(type(self))
            for f in dataclasses.fields(self):
                setattr(self, f.name, _convert(getattr(self, f.name), hints[f.name], where, f.name))
        validate(self, where)

    def to_dict(self) -> dict:
        """Every key as nested dicts and lists, as config.yaml records it."""
        return dataclasses.asdict(self)


#: what a config being built is named in errors: the file (and override) while
#: :func:`from_dict` builds it, else the class (a config constructed in Python)
_SOURCE: ContextVar[str] = ContextVar("config_source", default="ExperimentConfig")
#: whether the dataclass being built gets its fields from :func:`from_dict` (converted already)
_CONVERTED: ContextVar[bool] = ContextVar("config_converted", default=False)


@functools.cache
def type_hints(cls) -> dict:
    """``typing.get_type_hints(cls)``, resolved once per class (a config is converted and
    checked field by field many times in a sweep)."""
    return typing.get_type_hints(cls)


def _type_name(tp) -> str:
    if typing.get_origin(tp) in (typing.Union, types.UnionType):    # bool | None: "bool or null"
        return " or ".join("null" if a is type(None) else _type_name(a) for a in typing.get_args(tp))
    if typing.get_origin(tp) is not None:
        return str(tp).replace("typing.", "")
    return getattr(tp, "__name__", str(tp).replace("typing.", ""))


def _convert(value, tp, file: str, key: str, ref: str | None = None):
    """``value`` as type ``tp`` at dotted ``key``; ``ref`` is its row of the reference (list
    indices as ``[]``, mapping values as the mapping's key; default ``key``), which selects its
    :data:`RANGES`."""
    where = f"{file}: key '{key}'"
    ref = key if ref is None else ref
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if dataclasses.is_dataclass(tp):
        if isinstance(value, tp):            # a block given as an object in Python: checked too
            value = dataclasses.asdict(value)
        if not isinstance(value, dict):
            raise ConfigError(f"{where}: expected a mapping, got {value!r}")
        return from_dict(tp, value, file, key + ".", ref + ".")
    if tp is Any:
        return value
    if origin in (typing.Union, types.UnionType) and type(None) in args:   # X | None
        if value is None:
            return None
        rest = [a for a in args if a is not type(None)]
        return _convert(value, rest[0] if len(rest) == 1 else typing.Union[tuple(rest)], file, key, ref)
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true/false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                not np.isfinite(value) or float(value) != int(value):
            raise ConfigError(f"{where}: expected an integer, got {value!r}")
        return _in_range(int(value), where, ref)
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where}: expected a number, got {value!r}")
        return _in_range(float(value), where, ref)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {value!r}")
        return value
    if origin is list:
        if isinstance(value, (int, float)) and args[0] is float and not isinstance(value, bool):
            value = [value]
        if not isinstance(value, list):
            raise ConfigError(f"{where}: expected a list, got {value!r}")
        item_ref = ref + "[]" if dataclasses.is_dataclass(args[0]) else ref
        return [_convert(v, args[0], file, f"{key}[{k}]", item_ref) for k, v in enumerate(value)]
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{where}: expected a mapping, got {value!r}")
        return {_convert(k, args[0], file, key, ref): _convert(v, args[1], file, f"{key}.{k}", ref)
                for k, v in value.items()}
    raise ConfigError(f"{where}: unsupported type {_type_name(tp)}")  # pragma: no cover


def _in_range(value, where: str, ref: str):
    """``value`` if it lies in the range of key ``ref``; a float key without one must be finite."""
    interval = RANGES.get(ref, "(-inf, inf)")
    if not in_range(value, interval):
        raise ConfigError(f"{where}: must be in {interval}, got {value!r}")
    return value


def from_dict(cls, data: dict, file: str, prefix: str = "", ref: str | None = None):
    """Build dataclass ``cls`` from a mapping, rejecting unknown keys, wrong types and values
    outside their :data:`RANGES`."""
    ref = prefix if ref is None else ref
    if not isinstance(data, dict):
        raise ConfigError(f"{file}: expected a mapping of keys, got {data!r}")
    hints = type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = [k for k in data if k not in names]
    if unknown:
        raise ConfigError(f"{file}: unknown key '{prefix}{unknown[0]}' "
                          f"(known keys{' of ' + prefix[:-1] if prefix else ''}: {', '.join(names)})")
    values = {k: _convert(v, hints[k], file, prefix + str(k), ref + str(k)) for k, v in data.items()}
    token, converted = _SOURCE.set(file), _CONVERTED.set(True)
    try:
        return cls(**values)
    finally:
        _SOURCE.reset(token)
        _CONVERTED.reset(converted)


def compiles(cfg: ExperimentConfig, unset=None):
    """Whether (and how) a run of ``cfg`` compiles its Functions, the ``jit`` of its problems:
    ``solver.jit`` where set, else ``unset`` (what the caller, e.g. a sweep, decided for an
    unset key), else ``$INTENTDEMO_JIT`` or the process default
    (:func:`~intentdemo.solvers.compiled.jit_default`). With ``solver.fast_math`` never
    :data:`~intentdemo.solvers.compiled.BACKGROUND` but compiled from the first call (its
    results differ from the interpreted ones in the last digits)."""
    jit = cfg.solver.jit if cfg.solver.jit is not None else jit_default() if unset is None else unset
    return True if jit == BACKGROUND and cfg.solver.fast_math else jit


def load_config(source: str | Path, overrides: dict[str, Any] | None = None, *,
                origin: str = "override") -> ExperimentConfig:
    """Read and validate a YAML config: a path, or the name of a shipped config
    (:func:`~intentdemo.io.catalog.resolve_config`). ``overrides`` maps dotted keys to values
    (``{"rho2": 8, "noise.seed": 3, "solver.game.max_iterations": 50}``); each is checked exactly
    like a key in the file, and an error names it (``origin`` says where it came from, e.g.
    ``--set``). A scenario given as a relative path is resolved beside the file."""
    path = resolve_config(source)
    data = read_yaml(path)
    data = {} if data is None else data
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: the top level must be a mapping of keys")
    return _with_overrides(data, path, str(path), overrides, origin)


def make_config(config, overrides: dict[str, Any] | None = None, *,
                origin: str = "override") -> ExperimentConfig:
    """An :class:`ExperimentConfig` from a shipped config name or a path (:func:`load_config`),
    a mapping with the YAML's keys, or an ExperimentConfig (copied), with the dotted
    ``overrides`` applied and checked exactly like keys in a file."""
    if isinstance(config, (str, Path)):
        return load_config(config, overrides, origin=origin)
    if isinstance(config, ExperimentConfig):
        return _with_overrides(config.to_dict(), Path.cwd() / "config", "ExperimentConfig",
                               overrides, origin)
    if isinstance(config, dict):
        return _with_overrides(copy.deepcopy(config), Path.cwd() / "config", "config mapping",
                               overrides, origin)
    raise ConfigError(f"expected a config name, a path, a mapping or an ExperimentConfig, got "
                      f"{type(config).__name__}")


def _with_overrides(data: dict, path: Path, where: str, overrides, origin: str) -> ExperimentConfig:
    """The config of ``data`` (read from ``path``), then with each override set and checked. A
    scenario file given by a relative path is beside ``path`` in the file, in the current folder
    in an override (never looked up anywhere else)."""
    if isinstance(data.get("scenario"), str):
        data["scenario"] = _scenario_path(data["scenario"], path.parent)
    cfg = _config(data, path, where)
    for key, value in (overrides or {}).items():
        where = f"{origin} {key}={value if isinstance(value, str) else json.dumps(value, default=str)}"
        set_dotted(data, key, value, where)
        cfg = _config(data, path, where)
    return cfg


def _config(data: dict, path: Path, where: str) -> ExperimentConfig:
    cfg = from_dict(ExperimentConfig, data, where)
    if not cfg.scenario:
        raise ConfigError(f"{where}: key 'scenario' is required (a name or a path to a .py file)")
    cfg.scenario = _scenario_path(cfg.scenario, Path.cwd())
    validate(cfg, where)
    return cfg


def _scenario_path(scenario: str, folder: Path) -> str:
    """A scenario given as a relative path to a .py file, made absolute in ``folder``; a name
    (a shipped scenario) or an absolute path as it is."""
    if scenario.endswith(".py") and not Path(scenario).is_absolute():
        return str((folder / scenario).resolve())
    return scenario


def set_dotted(data: dict, key: str, value, where: str = "config") -> None:
    """``data[a][b][c] = value`` for the dotted key ``a.b.c`` (blocks created as needed)."""
    *head, last = key.split(".")
    for k, part in enumerate(head):
        data = data.setdefault(part, {})
        if not isinstance(data, dict):
            raise ConfigError(f"{where}: '{'.'.join(head[:k + 1])}' is not a block of keys")
    data[last] = value


def parse_assignment(text: str, where: str = "--set") -> tuple[str, Any]:
    """``KEY=VALUE`` → (key, YAML-parsed value), e.g. ``noise.seed=3`` → ("noise.seed", 3)."""
    key, sep, raw = text.partition("=")
    if not sep or not key.strip() or any(not part for part in key.strip().split(".")):
        raise ConfigError(f"{where} {text!r}: expected KEY=VALUE with a dotted key, e.g. rho2=8")
    return key.strip(), parse_yaml(raw, f"{where} {text!r}: the value")


def validate(cfg: ExperimentConfig, where: str) -> None:
    """Checks across keys that need no scenario (those that do are in :func:`theta_schedule`)."""
    for m in cfg.models:
        if m not in MODELS:
            raise ConfigError(f"{where}: key 'models': unknown model '{m}' (use {', '.join(MODELS)})")
    if not cfg.models:
        raise ConfigError(f"{where}: key 'models' is empty")
    if len(set(cfg.models)) != len(cfg.models):
        raise ConfigError(f"{where}: key 'models': a model is listed twice ({', '.join(cfg.models)})")
    for k in range(1, len(cfg.theta_schedule)):
        t_prev, t = cfg.theta_schedule[k - 1].t, cfg.theta_schedule[k].t
        if t <= t_prev:
            raise ConfigError(f"{where}: key 'theta_schedule[{k}].t': step t = {t} does not follow "
                              f"the previous entry's t = {t_prev} (list the entries in increasing t, "
                              "each t once)")
    for key, values, known in (("starts", cfg.compare.starts, STARTS),
                               ("closed_loop", cfg.compare.closed_loop, CLOSED_LOOP)):
        for v in values:
            if v not in known:
                raise ConfigError(f"{where}: key 'compare.{key}': unknown entry '{v}' (use {', '.join(known)})")
    if not cfg.compare.starts:
        raise ConfigError(f"{where}: key 'compare.starts' is empty (use {', '.join(STARTS)})")
    if "perturbed" in cfg.compare.starts and (cfg.compare.perturbations < 1 or not cfg.compare.perturbation_scale > 0):
        raise ConfigError(f"{where}: keys 'compare.perturbations' (≥ 1) and 'compare.perturbation_scale' "
                          f"(> 0) for the perturbed starts, got {cfg.compare.perturbations} and "
                          f"{cfg.compare.perturbation_scale}")
    cfg.solver.game.validate(where)
    check_penalties(cfg.solver.demonstration, where, "solver.demonstration")
    if cfg.solver.fast_math and not compiles(cfg):
        raise ConfigError(f"{where}: key 'solver.fast_math' needs compiled Functions "
                          "('solver.jit: true' or INTENTDEMO_JIT=1)")
    check_options(cfg.solver.nlp, where)
    if cfg.solver.demonstration_method not in DEMONSTRATION_METHODS:
        raise ConfigError(f"{where}: key 'solver.demonstration_method': unknown method "
                          f"'{cfg.solver.demonstration_method}' (use {', '.join(DEMONSTRATION_METHODS)})")


def theta_schedule(cfg: ExperimentConfig, scenario, where: str) -> np.ndarray:
    """θ*_t for t = 0..T (T+1, d) from the config's schedule or the scenario's constant θ*."""
    T, d = scenario.horizon, scenario.d
    out = np.tile(scenario.theta_true, (T + 1, 1))
    for k, e in enumerate(cfg.theta_schedule):          # in increasing t (see validate)
        key = f"{where}: key 'theta_schedule[{k}]'"
        if len(e.theta) != d:
            raise ConfigError(f"{key}: theta has {len(e.theta)} entries, the scenario's θ has {d}")
        if not 0 <= e.t <= T:
            raise ConfigError(f"{key}: step t = {e.t} is outside the horizon 0..{T} (t is a step "
                              f"index; time t·dt, dt = {scenario.dt:g} s)")
        out[e.t:] = e.theta
    return out


def noise_sigma(cfg: ExperimentConfig, scenario, where: str) -> np.ndarray:
    names = [p.name for p in scenario.players]
    for name in cfg.noise.sigma:
        if name not in names:
            raise ConfigError(f"{where}: key 'noise.sigma.{name}': no such player "
                              f"(players: {', '.join(names)})")
    return np.array([cfg.noise.sigma.get(n, 0.0) for n in names])


def _field_docs(cls) -> dict[str, str]:
    """The ``#:`` comment of every field of a dataclass (its one-line documentation)."""
    docs = {}
    for base in reversed([c for c in cls.__mro__ if dataclasses.is_dataclass(c)]):
        for line in inspect.getsource(base).splitlines():
            m = re.match(r"\s+(\w+):[^#]*#:\s*(.*)$", line)
            if m:
                docs[m.group(1)] = m.group(2).strip()
    return docs


def reference_rows(cls=ExperimentConfig, prefix: str = "") -> list[tuple[str, str, str, str]]:
    """(key, type, default, meaning) for every YAML key, nested blocks included, in order."""
    rows, docs, hints = [], _field_docs(cls), type_hints(cls)
    for f in dataclasses.fields(cls):
        tp, key = hints[f.name], prefix + f.name
        default = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
        if dataclasses.is_dataclass(tp):
            rows.append((key, "mapping", "", docs.get(f.name, "")))
            rows += reference_rows(tp, key + ".")
        else:
            if typing.get_origin(tp) is list and typing.get_args(tp) and \
                    dataclasses.is_dataclass(typing.get_args(tp)[0]):
                item = typing.get_args(tp)[0]
                rows.append((key, f"list of {item.__name__}", json_default(default), docs.get(f.name, "")))
                rows += reference_rows(item, key + "[].")
                continue
            allowed = f" in {RANGES[key]}" if key in RANGES else ""
            rows.append((key, _type_name(tp) + allowed, json_default(default), docs.get(f.name, "")))
    return rows


def json_default(value) -> str:
    if isinstance(value, float) and np.isinf(value):
        return "inf"
    return yaml.safe_dump(value, default_flow_style=True).strip().removesuffix("\n...").removesuffix(" ...")


def reference_markdown() -> str:
    """The YAML reference table of docs/yaml_reference.md (``intentdemo reference``)."""
    lines = ["| key | type | default | meaning |", "|---|---|---|---|"]
    for key, tp, default, meaning in reference_rows():
        default = f"`{default}`" if default else ""
        lines.append(f"| `{key}` | {tp} | {default} | {meaning.replace('|', chr(92) + '|')} |")
    return "\n".join(lines) + "\n"
