"""Interaction models: how player 1 acts, what the uncertain players act on, whether they learn.

Each model is an :class:`InteractionModel` registered by name (:func:`register_model`); a config's
``models:`` list names them, the simulator runs them, and their runs appear in results.json under
their names. The paper's three are three registrations:

* ``active``   — Algorithm 1: player 1 plays the teaching law π̄¹_t(z), z = (x, b, θ*_t); the
  uncertain players act on their estimates and learn from player 1's executed action;
* ``passive``  — player 1 plays its complete-information FNE policy π¹_t(x; θ*_t); the others
  act on their estimates and learn;
* ``complete`` — everybody knows θ*: every player plays πⁱ_t(x; θ*_t), nobody learns.

A new model is one more registration (a combination of the three choices below, or a subclass
overriding :meth:`InteractionModel.player1` / :meth:`InteractionModel.acted_on`), e.g. "frozen
beliefs": ``register_model(InteractionModel("frozen", teaches=True, informed=False,
learns=False))``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np


@dataclass(frozen=True)
class InteractionModel:
    """One interaction model (see the module doc)."""

    name: str
    teaches: bool    #: player 1 plays the teaching law π̄¹_t(z) (so it needs the demonstration solve), else π¹_t(x; θ*_t)
    informed: bool   #: the uncertain players act on θ*_t (complete information), else on their estimates
    learns: bool     #: the uncertain players' beliefs follow player 1's executed actions, else stay at b₀
    description: str = ""

    def player1(self, t: int, z: np.ndarray, x: np.ndarray, theta: np.ndarray,
                teaching: Callable | None, fne: Callable) -> np.ndarray:
        """u¹_t: ``teaching(t, z)`` or player 1's FNE law ``fne(t, (x, θ*_t))``."""
        return teaching(t, z) if self.teaches else fne(t, np.concatenate([x, theta]))

    def acted_on(self, theta: np.ndarray, means: np.ndarray) -> np.ndarray:
        """What the uncertain players put into their policies, d × N_uncertain: θ*_t or their
        estimate means."""
        return np.tile(theta[:, None], (1, means.shape[1])) if self.informed else means


MODELS: dict[str, InteractionModel] = {}


def register_model(model: InteractionModel) -> InteractionModel:
    """Make ``model`` available by its name (in configs, :func:`.simulate.simulate`, results)."""
    MODELS[model.name] = model
    return model


def informed(name: str) -> bool:
    """Whether the uncertain players of model ``name`` act on θ* (their estimate is θ* itself);
    False for a model not registered here (e.g. in a results.json written elsewhere)."""
    return name in MODELS and MODELS[name].informed


def interaction_model(name: str) -> InteractionModel:
    """The registered model ``name`` (ValueError naming the known ones otherwise)."""
    if name not in MODELS:
        raise ValueError(f"unknown interaction model '{name}' (use one of {', '.join(MODELS)})")
    return MODELS[name]


register_model(InteractionModel("active", teaches=True, informed=False, learns=True,
                                description="Algorithm 1: player 1 teaches, the others learn"))
register_model(InteractionModel("passive", teaches=False, informed=False, learns=True,
                                description="player 1 plays its FNE policy, the others learn"))
register_model(InteractionModel("complete", teaches=False, informed=True, learns=False,
                                description="everybody knows θ*"))
# the learner-model comparisons of :mod:`.learners` (the ``learners:`` key): player 1 teaches as in
# ``active``, with the learners' true model (oracle) or one fitted to the play (inferred); which
# model and which teaching law is set up in :func:`.experiment.simulate_model`
register_model(InteractionModel("active_oracle", teaches=True, informed=False, learns=True,
                                description="player 1 teaches knowing the learners' true model"))
register_model(InteractionModel("active_inferred", teaches=True, informed=False, learns=True,
                                description="player 1 fits the learners' model, then re-plans"))
