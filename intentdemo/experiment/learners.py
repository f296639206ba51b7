"""When the demonstrator's learner model is wrong, and how inferring it helps.

The ``learners:`` config key gives the simulated learners' *true* estimator parameters where they
differ from the ones the demonstrator assumes (the scenario's): player → {step, initial} for a
gradient-MLE estimate, {prior_mean, prior_cov, noise_cov} for a Gaussian belief. The game and
every player's costs are unchanged; only the estimate dynamics bʲ⁺ = gʲ(bʲ, x, u¹) (and, with
``solver.game.expansion: prior | grid``, the policy family built around the prior) differ.

Interaction models that use it (besides ``active``, whose demonstrator plans with its model and
tracks the learners' beliefs with that model, and ``passive``):

* ``active_oracle`` — the demonstrator knows the learners' true model (plans and tracks with it);
* ``active_inferred`` — infer, then demonstrate: the demonstrator starts as ``active``, fits the
  learner model (:mod:`intentdemo.inference`) to the first ``fit.replan_at`` steps of the play it has
  observed, re-plans its teaching law with the fitted model and continues from the fitted belief
  b̂_K, tracking it with the fitted model.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..games.belief_system import BeliefSystem
from ..games.family import family_shape, learner_families
from ..inference.learner_fit import FitOptions, FitResult, LearnerFit
from ..inference.observations import Observations, as_observations
from ..io.errors import ConfigError, SolverError
from ..model.estimators import Estimator
from ..model.interaction import informed
from .demonstration import demonstrate, teaching_law

#: at most this many fit / policy-family alternations (``solver.game.expansion: prior | grid``)
FAMILY_ROUNDS = 10

def learner_estimators(scenario, overrides: dict, where: str) -> dict[str, Estimator]:
    """The uncertain players' true estimators from the ``learners:`` block (validated)."""
    sc, d, m1 = scenario, scenario.d, scenario.control_sizes[0]
    out = {}
    for name, values in overrides.items():
        key = f"{where}: key 'learners.{name}'"
        sub = f"{where}: key 'learners.{name}.{{}}'"
        if name not in [p.name for p in sc.players if p.uncertain]:
            raise ConfigError(f"{key}: not an uncertain player (uncertain: "
                              f"{', '.join(p.name for p in sc.players if p.uncertain)})")
        est = sc.players[sc.player_index(name)].estimator
        if not isinstance(values, dict):
            raise ConfigError(f"{key}: expected a mapping of estimator parameters "
                              f"({', '.join(est.PARAMETERS)})")
        current = est.parameter_values(m1)
        numeric = {}
        for field, value in values.items():
            if field not in est.PARAMETERS:
                raise ConfigError(f"{sub.format(field)}: the {est.kind} estimator has no parameter "
                                  f"'{field}' (parameters: {', '.join(est.PARAMETERS)})")
            try:
                arr = np.asarray(value, float)
            except (TypeError, ValueError):
                raise ConfigError(f"{sub.format(field)}: expected numbers, got {value!r}") from None
            shape = current[field].shape
            if arr.size == 1 and len(shape) == 2:
                arr = arr.reshape(()) * np.eye(shape[0])
            if arr.size != int(np.prod(shape)) or not np.all(np.isfinite(arr)):
                raise ConfigError(f"{sub.format(field)}: expected {int(np.prod(shape))} finite numbers "
                                  f"(shape {shape}), got {value!r}")
            numeric[field] = float(arr) if not shape else arr.reshape(shape)
        true = est.with_parameters(**numeric)
        true.validate(d, m1, key)
        out[name] = true
    return out


def check_learner_models(cfg, scenario, where: str) -> None:
    """The checks of ``learners:``, ``fit.models`` and ``fit.replan_at`` that need the scenario
    (before any solve)."""
    learner_estimators(scenario, cfg.learners, where)
    if "active_inferred" in cfg.models and not 1 <= cfg.fit.replan_at < scenario.horizon:
        raise ConfigError(f"{where}: model 'active_inferred' needs key 'fit.replan_at' in "
                          f"1..{scenario.horizon - 1} (the steps observed before the learner model is "
                          f"fitted and the demonstration re-planned), got {cfg.fit.replan_at}")
    for model in cfg.fit.models:
        if model not in cfg.models:
            raise ConfigError(f"{where}: key 'fit.models': '{model}' is not one of the models run "
                              f"({', '.join(cfg.models)})")
        if informed(model):
            raise ConfigError(f"{where}: key 'fit.models': in '{model}' the learners act on θ*: "
                              "there are no estimate dynamics to fit")


def learner_setup(setup, cfg, where: str):
    """The learners' true model from ``learners:`` (None when the block is empty)."""
    if not cfg.learners:
        return None
    return model_setup(setup, learner_estimators(setup.scenario, cfg.learners, where), cfg, where)


def learner_fits(cfg, setup, truth, runs: dict, laws: dict, where: str) -> dict:
    """The learner fits of an experiment, each with the learners' true values: every run of
    ``fit.models`` fitted as a whole, and active_inferred's re-plan fit (``active_inferred.replan``)."""
    true_scenario = (truth or setup).scenario
    out = {}
    for model in cfg.fit.models:
        obs = as_observations(runs[model], setup.scenario)
        out[model] = fit_learners(setup, cfg, obs, cfg.fit, f"{where}: fit of {model}") \
            .against(true_scenario)
    inferred = laws.get("active_inferred")
    if inferred is not None and inferred.fit is not None:
        out["active_inferred.replan"] = inferred.fit.against(true_scenario)
    return out


def fit_learners(setup, cfg, obs: Observations, options: FitOptions, where: str) -> FitResult:
    """The learner fit (:class:`~intentdemo.inference.learner_fit.LearnerFit`) of the observed play
    ``obs`` against an experiment's prepared game solve ``setup``. With ``solver.game.expansion:
    prior | grid`` the learners' policy family is built around their prior, so it depends on the
    fitted μ₀ (Σ₀): the fit and the family are then alternated until the family no longer changes
    (``diagnostics.family_rounds``)."""
    result = LearnerFit(setup.system, setup.params, obs, options, where).solve()
    rounds = 1
    while setup.families is not None and rounds < FAMILY_ROUNDS:
        refreshed = model_setup(setup, result.estimators, cfg, where)
        if np.allclose(refreshed.params, setup.params, rtol=1e-9, atol=1e-12):
            break
        setup, rounds = refreshed, rounds + 1
        result = LearnerFit(setup.system, setup.params, obs, options, where).solve()
    result.diagnostics["family_rounds"] = rounds
    return result


def with_estimators(scenario, estimators: dict[str, Estimator]):
    """The scenario with some uncertain players' estimators replaced (everything else shared)."""
    players = [dataclasses.replace(p, estimator=estimators[p.name]) if p.name in estimators else p
               for p in scenario.players]
    return dataclasses.replace(scenario, players=players)


def model_setup(setup, estimators: dict[str, Estimator], cfg, where: str):
    """The experiment :class:`~intentdemo.experiment.pipeline.Setup` with another learner model: its belief
    system and its policy families (re-solved only where the expansion depends on the prior)."""
    sc = with_estimators(setup.scenario, estimators)
    families = setup.families if cfg.solver.game.expansion == "truth" else \
        learner_families(sc, cfg.solver.game, where=f"{where}: key 'solver.game.expansion'")
    system = BeliefSystem(sc, cfg.rho1, cfg.rho2, jit=setup.system.jit,
                          family_shape=family_shape(families))
    return dataclasses.replace(setup, scenario=sc, system=system, families=families)


class InferThenDemonstrate:
    """Teaching law of ``active_inferred``: the config's model's law for t < K; at K the learner
    model is fitted to the K observed steps, the demonstration re-planned with it, and the law
    applied at the fitted model's tracked belief (b̂_K from the fit, then its own updates).

    Called as a teaching law ``(t, z) -> u¹`` (z: the demonstrator's tracked state) and told the
    executed play through :meth:`observe`."""

    def __init__(self, setup, law, cfg, where: str):
        self.setup, self.law, self.cfg, self.where = setup, law, cfg, where
        self.K = cfg.fit.replan_at
        self.X, self.U = [], []
        self.fit = None
        self.fitted = None          # the fitted model's Setup
        self.fitted_law = None
        self.z = None               # the demonstrator's belief state under the fitted model

    def __call__(self, t: int, z: np.ndarray) -> np.ndarray:
        if t < self.K:
            return self.law(t, z)
        n, nz = self.setup.scenario.n, self.fitted.system.nz
        self.z[:n] = z[:n]
        self.z[nz - self.setup.scenario.d:] = z[-self.setup.scenario.d:]      # θ*_t
        return self.fitted_law(t, self.z)

    def observe(self, t: int, x: np.ndarray, u: np.ndarray) -> None:
        """The executed step t: (x_t, u_t); at t = K−1 fit and re-plan."""
        if t >= self.K:
            self.z = np.asarray(self.fitted.system.observe(self.z, u, self.fitted.params[t])).ravel()
            return
        self.X.append(np.array(x, float))
        self.U.append(np.array(u, float))
        if t == self.K - 1:
            self._replan()

    def _replan(self) -> None:
        obs = Observations(np.array(self.X), np.array(self.U), None, "the play before the re-plan")
        self.fit = fit_learners(self.setup, self.cfg, obs, self.cfg.fit,
                                f"{self.where}: active_inferred")
        if not self.fit.converged:
            raise SolverError(f"{self.where}: active_inferred: the learner fit at t = {self.K} did not "
                              f"converge ({self.fit.diagnostics['status']})")
        self.fitted = model_setup(self.setup, self.fit.estimators, self.cfg, self.where)
        demo = demonstrate(self.fitted, self.cfg, self.where)
        self.fitted_law = teaching_law(self.fitted, self.cfg, demo, self.where)
        sc, n = self.setup.scenario, self.setup.scenario.n
        self.z = np.concatenate([np.zeros(n), self.fit.beliefs[self.K], sc.theta_true])
