"""Memory estimate of a run, checked before anything is built (``resources.max_memory_gib``).

The estimate counts what a run stores per step t = 0..T−1, in doubles::

    bytes ≈ T · 8 · [16 · (K·N·(ñ + m)² + (n_z + m¹)²) + 4 · N·(ñ + m)² + 60 · (n_z + m¹)² (NLP only)]
            + JSON

with ñ = n + d the game state (x, θ), m the joint control size, N players, K the game solves
kept (``solver.game.grid_nodes`` to the power d for the grid expansion, else 1; 2 for the truth
expansion when the learners assume another information structure than the one played),
n_z = n + Σⱼ |bʲ| + d the demonstration state (x, beliefs, θ*) and m¹ player 1's control size;
the factors 16 (iLQ solvers: linearisations, quadratisations, policies, value functions, trial
copies) and 60
(Ipopt's KKT system) were measured on the shipped scenarios (docs/errors.md), 4 is the
self-verification's Nash test (:mod:`~intentdemo.experiment.verify`: the game's LQ approximations at the equilibrium
and of a best response held at once; measured 3.3 on the lunar lander at T = 6000), and JSON is
the results of every model (:func:`json_bytes`) held as text once.

What a process keeps of the structures it built (scenarios, problems, belief systems shared by a
sweep's points) is bounded by :class:`RecentCache`.
"""

from __future__ import annotations

import threading
from collections import OrderedDict

from .errors import ConfigError

GIB = 2 ** 30
_ILQ, _NLP, _VERIFY = 16, 60, 4                   # measured factors (module docstring)
JSON_NUMBER_BYTES = 24          # a number as JSON text, about (measured; module docstring)


def sizes(scenario) -> dict:
    """n, d, m, N, m¹ and n_z of a scenario (the symbols of the module docstring)."""
    n, d = scenario.n, scenario.d
    beliefs = sum(p.estimator.size(d) for p in scenario.players if p.uncertain)
    return {"n": n, "d": d, "m": sum(scenario.control_sizes), "N": len(scenario.players),
            "m1": scenario.control_sizes[0], "nz": n + beliefs + d, "beliefs": beliefs}


def json_bytes(scenario, models: int) -> int:
    """The results of ``models`` interaction models as JSON text: per step x, u, θ̂ (and Σ),
    θ*, the stage costs and an action time, about 24 characters a number."""
    s = sizes(scenario)
    per_step = s["n"] + s["m"] + s["beliefs"] + s["d"] + s["N"] + 2
    return models * (scenario.horizon + 1) * per_step * JSON_NUMBER_BYTES


def estimate_bytes(scenario, *, models: int, nlp: bool, game_solves: int = 1) -> int:
    """The memory estimate of the module docstring."""
    s = sizes(scenario)
    game = game_solves * s["N"] * (s["n"] + s["d"] + s["m"]) ** 2
    demo = (s["nz"] + s["m1"]) ** 2
    checks = _VERIFY * s["N"] * (s["n"] + s["d"] + s["m"]) ** 2
    per_step = 8 * (_ILQ * (game + demo) + checks + (_NLP * demo if nlp else 0))
    return scenario.horizon * per_step + json_bytes(scenario, models)


def check_memory(cfg, scenario, where: str, *, nlp: bool = False) -> None:
    """ConfigError (with the estimate) when the run of ``cfg`` would need more memory than
    ``resources.max_memory_gib``; called before the belief system or any solver is built."""
    nlp = nlp or cfg.solver.demonstration_method != "ilqr"
    opt = cfg.solver.game
    solves = {"grid": opt.grid_nodes ** scenario.d, "prior": 1,
              "truth": 2 if opt.mismatched else 1}[opt.expansion]
    need = estimate_bytes(scenario, models=len(cfg.models), nlp=nlp, game_solves=solves)
    limit = cfg.resources.max_memory_gib
    if need > limit * GIB:
        s = sizes(scenario)
        raise ConfigError(
            f"{where}: the run would need about {need / GIB:.3g} GiB of memory (horizon T = "
            f"{scenario.horizon}, n = {s['n']}, m = {s['m']}, demonstration state n_z = {s['nz']}"
            f"{', NLP' if nlp else ''}), more than key 'resources.max_memory_gib' = {limit:g}: "
            "shorten the horizon (parameters.horizon) or raise resources.max_memory_gib")


class RecentCache:
    """A map shared by the threads of a process, holding at most ``size`` entries: the least
    recently used one is dropped beyond that, so a long sweep keeps the builds of a bounded
    number of structures. ``lock`` also serialises what its users build around it."""

    def __init__(self, size: int):
        self.size, self.lock, self._items = size, threading.Lock(), OrderedDict()

    def get(self, key, default=None):
        """The entry of ``key`` (now the most recently used), else ``default``."""
        with self.lock:
            if key not in self._items:
                return default
            self._items.move_to_end(key)
            return self._items[key]

    def setdefault(self, key, value):
        """The entry of ``key``, ``value`` stored first if it has none; now the most recently used."""
        with self.lock:
            out = self._items.setdefault(key, value)
            self._keep(key)
            return out

    def put(self, key, value) -> None:
        """Store ``value`` as the entry of ``key``, the most recently used."""
        with self.lock:
            self._items[key] = value
            self._keep(key)

    def clear(self) -> None:
        """Forget every entry."""
        with self.lock:
            self._items.clear()

    def _keep(self, key) -> None:
        self._items.move_to_end(key)
        while len(self._items) > self.size:
            self._items.popitem(last=False)
