"""A hard constraint g ≤ 0 (or = 0), as a scenario declares it (``sc.constraint``) and a solver's
problem holds it (``ILQProblem.constraints``): one declaration type for both layers."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import casadi as ca
import numpy as np

#: when a constraint holds: at every stage t = 0..T−1 on (x_t, u_t, p_t), at the end on x_T, or both
WHEN = ("stage", "terminal", "both")


@dataclass(eq=False)
class Constraint:
    """g(x, u, p; κ) ≤ 0 componentwise, or = 0 if ``equality`` (g an SX column; ``players``:
    None for a constraint shared by every player, else the indices of the players subject to
    it; ``when``: one of :data:`WHEN`). In a scenario x is the game's x̃ = (x, θ) and p none."""

    name: str
    g: ca.SX
    players: tuple[int, ...] | None = None
    when: str = "stage"
    equality: bool = False

    @property
    def size(self) -> int:
        return self.g.numel()

    @property
    def stage(self) -> bool:
        return self.when in ("stage", "both")

    @property
    def terminal(self) -> bool:
        return self.when in ("terminal", "both")

    def subject(self, n_players: int) -> tuple[int, ...]:
        """The players subject to the constraint."""
        return tuple(range(n_players)) if self.players is None else self.players

    def violation(self, g: np.ndarray) -> np.ndarray:
        """max(0, g) (inequality) or |g| (equality), elementwise."""
        return np.abs(g) if self.equality else np.maximum(g, 0.0)

    def signature(self) -> str:
        """Everything of the declaration but g (which the problem's fingerprint serialises)."""
        return f"{self.name}|{self.players}|{self.when}|{self.equality}"

    def to_dict(self, names: Sequence[str]) -> dict:
        """As results.json records it (players by name, ``null`` when shared)."""
        return {"name": self.name, "size": self.size, "when": self.when, "equality": self.equality,
                "players": None if self.players is None else [names[i] for i in self.players]}
