"""Time-varying affine feedback laws u_t(x) = u_ref_t − P_t (x − x_ref_t)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class AffinePolicy:
    """u_t(x) = u_ref_t − P_t (x − x_ref_t), t = 0..T−1 (feed-forward α folded into u_ref).

    For a game over x̃ = (x, θ) the columns of P_t belonging to θ give ∂π/∂θ = −P_t[:, θ].
    """

    x_ref: np.ndarray  #: x_ref_t, (T, n)
    u_ref: np.ndarray  #: u_ref_t, (T, m)
    P: np.ndarray      #: the gains P_t, (T, m, n)

    @property
    def horizon(self) -> int:
        """T, the number of steps."""
        return self.u_ref.shape[0]

    def __call__(self, t: int, x: np.ndarray) -> np.ndarray:
        return self.u_ref[t] - self.P[t] @ (x - self.x_ref[t])

    def rows(self, sl: slice) -> "AffinePolicy":
        """The law of a subset of the controls (one player's rows)."""
        return AffinePolicy(self.x_ref, self.u_ref[:, sl], self.P[:, sl])

    def flat(self) -> np.ndarray:
        """Per-step data [vec(P_t) (column-major), u_ref_t, x_ref_t], shape (T, m·n + m + n)."""
        T, m, n = self.P.shape
        return np.hstack([self.P.transpose(0, 2, 1).reshape(T, m * n), self.u_ref, self.x_ref])
