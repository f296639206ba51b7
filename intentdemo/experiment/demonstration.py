"""Step 2 of Algorithm 1: player 1's demonstration solve and the teaching law π̄¹_t(z) made from it.

:func:`demonstrate` solves the demonstration problem by iLQR (the exact LQR for LQ games),
control-limited when player 1 has declared control bounds. A ``solver.demonstration_method`` is a
registered :class:`DemonstrationMethod` that turns that solution into the law the teaching models
play: ``ilqr`` (iLQR's feedback law), ``nlp`` (Ipopt warm-started from iLQR, TV-LQR about its plan)
or ``nlp_receding`` (the NLP re-solved from every step); a new method is one more
:func:`register_method`. The functions take an experiment's :class:`~.pipeline.Setup` (its belief
system, z₀ and the per-step parameters p_t) and its :class:`~.config.ExperimentConfig` ``cfg``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from ..io.errors import SolverError
from ..model.scenario import Scenario
from ..solvers.augmented_lagrangian import solve_constrained_ilqr
from ..solvers.box_ilqr import ClippedPolicy
from ..solvers.ilqr import ILQRResult
from ..solvers.nlp import DemonstrationNLP, RecedingHorizon, feedback_policy, solve_nlp


def demonstrate(setup, cfg, where: str) -> ILQRResult:
    """Step 2 by iLQR (the exact LQR for LQ games), control-limited (box-DDP) when player 1 has
    declared control bounds, subject to its hard constraints by the augmented-Lagrangian outer
    loop (without any: exactly iLQR's or box-DDP's result). Raises SolverError unless it
    converged or stopped infeasible (then the result is invalid: its ``constraint_violation``
    names the constraint and step)."""
    bounds = player1_bounds(setup.scenario)
    kw = dict(params=setup.params, options=cfg.solver.demonstration)
    if bounds is not None:
        kw.update(lower=bounds.lower, upper=bounds.upper)
    demo = solve_constrained_ilqr(setup.system.problem, setup.z0, **kw)
    if not (demo.converged or demo.status == "infeasible"):
        raise SolverError(f"{where}: player 1's demonstration problem did not converge ({demo.reason})")
    return demo


@dataclass(frozen=True)
class DemonstrationMethod:
    """A ``solver.demonstration_method``: how the teaching law π̄¹_t(z) is made from iLQR's
    solution of the demonstration problem (``law(setup, cfg, demo, where)`` -> (t, z) ↦ u¹)."""

    name: str
    law: Callable[..., Callable]
    description: str = ""


DEMONSTRATION_METHODS: dict[str, DemonstrationMethod] = {}


def register_method(method: DemonstrationMethod) -> DemonstrationMethod:
    """Make ``method`` available as a value of ``solver.demonstration_method``."""
    DEMONSTRATION_METHODS[method.name] = method
    return method


def nlp_plan(setup, cfg, demo: ILQRResult, where: str):
    """The NLP (options ``solver.nlp``) and its plan, warm-started from iLQR (primal + dual)."""
    problem, params = setup.system.problem, setup.params
    nlp = DemonstrationNLP(problem, options=cfg.solver.nlp, **setup.system.nlp_constraints())
    plan = solve_nlp(nlp, setup.z0, params=params,
                     init=nlp.start_from("warm_primal_dual", setup.z0, params, demo))
    if not plan.converged:
        raise SolverError(f"{where}: {plan.reason}")
    return nlp, plan


def _tvlqr_about_nlp_plan(setup, cfg, demo, where):
    _, plan = nlp_plan(setup, cfg, demo, where)
    return feedback_policy(setup.system.problem, plan.X, plan.U, setup.params)


def _receding_nlp(setup, cfg, demo, where):
    nlp, plan = nlp_plan(setup, cfg, demo, where)
    return RecedingHorizon(nlp, setup.params, plan)


register_method(DemonstrationMethod("ilqr", lambda setup, cfg, demo, where: ilqr_law(setup, demo),
                                    "iLQR's feedback law (clipped to player 1's control bounds)"))
register_method(DemonstrationMethod("nlp", _tvlqr_about_nlp_plan,
                                    "Ipopt warm-started from iLQR, TV-LQR about its plan"))
register_method(DemonstrationMethod("nlp_receding", _receding_nlp,
                                    "the NLP re-solved from every step"))


def teaching_law(setup, cfg, demo: ILQRResult, where: str):
    """The teaching law π̄¹_t(z) of ``solver.demonstration_method`` (a registered method)."""
    return DEMONSTRATION_METHODS[cfg.solver.demonstration_method].law(setup, cfg, demo, where)


def ilqr_law(setup, demo: ILQRResult):
    """iLQR's feedback law u¹ = ū − K(z − z̄), clipped to player 1's control bounds if declared."""
    bounds = player1_bounds(setup.scenario)
    return demo.policy if bounds is None else ClippedPolicy(demo.policy, bounds.lower, bounds.upper)


def player1_bounds(scenario: Scenario):
    """Player 1's declared control bounds (or None)."""
    return scenario.control_bounds.get(scenario.players[0].name)
