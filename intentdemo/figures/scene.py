"""The x–y scene of a scenario, drawn through three optional hooks of its scenario file:

* ``scene(ax, theta, p)`` — the static scene (lanes, table, pot, landing pad, …) for the θ*
  values in the rows of ``theta`` (shape (k, d)); it sets the axis limits and labels (with units);
* ``bodies(x, p) -> {body: (X, Y)}`` — where the moving bodies are in the plane; ``x`` maps state
  names to values (numbers for one instant, arrays over time for a path);
* ``draw(ax, x, theta, estimates, p)`` — the bodies at one instant (``x``: state values by name,
  ``theta``: θ*_t, ``estimates``: {uncertain player: its estimate mean});
* ``pose(ax, x, color, p)`` — a faint outline of the bodies at one instant in a model's colour
  (the furniture's table as a rod), for the paths' figure.

A declaration ``INTENT_IN_SCENE = ("gx", "gy")`` names the intent's components that are
coordinates of the scene's plane: the scene figure then draws each learner's estimate there too
(its path and, for a Gaussian belief, its 1σ ellipses).

The per-run scene figure draws ``scene`` once, every model's ``bodies`` paths and its ``pose``
every ≈ T/10 steps; the animation draws ``scene``, the paths so far (trails) and ``draw`` in
every frame. Without hooks the first
two states are one body, drawn as a point in their plane (a single state: on a line).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..io.errors import ScenarioError
from ..model.scenario import Quantity, scenario_module


@dataclass
class Scene:
    """A scenario's scene hooks bound to its state quantities and parameters ``p``."""

    states: list[Quantity]
    parameters: dict
    scene_hook: Callable | None = None
    bodies_hook: Callable | None = None
    draw_hook: Callable | None = None
    pose_hook: Callable | None = None
    intent_plane: tuple[int, int] | None = None   # the θ components drawn as the plane's (x, y)

    def static(self, ax, theta) -> None:
        """The static scene for the θ* values in the rows of ``theta``."""
        theta = np.atleast_2d(np.asarray(theta, float))
        if self.scene_hook is not None:
            self.scene_hook(ax, theta, self.parameters)
        else:
            a = self.states[0]
            ax.set(xlabel=a.axis_label,
                   ylabel=self.states[1].axis_label if len(self.states) > 1 else "(one state only)")

    def bodies(self, x: dict) -> dict[str, tuple]:
        """{body: (X, Y)} for state values ``x`` by name (one instant or whole paths)."""
        if self.bodies_hook is not None:
            return self.bodies_hook(x, self.parameters)
        X = x[self.states[0].name]
        return {"": (X, x[self.states[1].name] if len(self.states) > 1 else 0 * X)}

    def draw(self, ax, x: dict, theta, estimates: dict) -> None:
        """The bodies at one instant."""
        if self.draw_hook is not None:
            self.draw_hook(ax, x, np.asarray(theta, float), estimates, self.parameters)
            return
        for name, (X, Y) in self.bodies(x).items():
            ax.plot([X], [Y], "o", color="0.2", label=name or None)

    def pose(self, ax, x: dict, color) -> None:
        """The bodies' outline at one instant in ``color`` (nothing without a ``pose`` hook)."""
        if self.pose_hook is not None:
            self.pose_hook(ax, x, color, self.parameters)


def scene_of(source: str, states: list[Quantity], parameters: dict,
             intents: list[Quantity] = ()) -> Scene:
    """The Scene of scenario ``source`` (a name or a path, as results.json records it); the
    scenario file is imported for its hooks only (nothing is built or solved). A file that
    cannot be found gives the hook-less scene, with a warning. ``intents``: the intent's
    quantities, which ``INTENT_IN_SCENE`` names."""
    try:
        module = scenario_module(source)
    except ScenarioError as exc:
        warnings.warn(f"drawing the scene without the scenario's hooks: {exc}", stacklevel=2)
        module = None
    names = [q.name for q in intents]
    plane = getattr(module, "INTENT_IN_SCENE", None)
    if plane is not None and not (len(plane) == 2 and set(plane) <= set(names)):
        warnings.warn(f"scenario {source}: INTENT_IN_SCENE = {plane!r} does not name two of the "
                      f"intent's components ({', '.join(names)}): the estimates are not drawn in "
                      "the scene", stacklevel=2)
        plane = None
    return Scene(states, parameters,
                 *(getattr(module, h, None) for h in ("scene", "bodies", "draw", "pose")),
                 intent_plane=None if plane is None else (names.index(plane[0]), names.index(plane[1])))
