"""Estimate (belief) dynamics θ̂⁺ = g(θ̂, x, u¹) of an uncertain player, as CasADi expressions.

Each estimator stores its estimate in a flat vector b (the belief state) and builds g from the
state x before the step, player 1's observed action u¹ and a prediction π¹(x; θ) of that action
(the complete-information FNE policy, affine in θ).

* :class:`GradientMLE` — point estimate, paper eq. (4):
  θ̂⁺ = θ̂ − α ∇_θ̂ ‖u¹ − π¹(x; θ̂)‖². The gradient is the exact one, *with* its factor 2:
  θ̂⁺ = θ̂ + 2α K_θᵀ (u¹ − π¹(x; θ̂)) with K_θ = ∂π¹/∂θ. The paper's appendix drops the 2, so the
  paper's step α_paper equals 2α here, and Proposition 1's contraction factor reads
  σ_max(I − 2α K_θᵀK_θ).
* :class:`GaussianBelief` — b = N(μ, Σ) with likelihood u¹ ~ N(π¹(x; θ), R) (R = I by default),
  the paper's discrete update of Sec. V-B with G = ∂π¹/∂θ:
  μ⁺ = μ + Σ Gᵀ (R + G Σ Gᵀ)⁻¹ (u¹ − π¹(x; μ)),  Σ⁺ = Σ − Σ Gᵀ (R + G Σ Gᵀ)⁻¹ G Σ.
  For a policy affine in θ this is the exact Bayes posterior (a Kalman measurement update).
"""

from __future__ import annotations

import copy
from abc import ABC, abstractmethod
from typing import Callable

import casadi as ca
import numpy as np

from ..io.errors import ScenarioError

Prediction = Callable[[ca.SX], ca.SX]  # θ ↦ π¹(x; θ) (x and the policy data already bound)


class Estimator(ABC):
    """How an uncertain player turns observed actions u¹ into an estimate of θ."""

    kind: str = ""

    @abstractmethod
    def size(self, d: int) -> int:
        """Length of the belief vector b for an intent of dimension d."""

    @abstractmethod
    def initial_state(self, d: int) -> np.ndarray:
        """b₀ (the common-knowledge prior)."""

    @abstractmethod
    def mean(self, b: ca.SX, d: int) -> ca.SX:
        """The point estimate the player acts on (θ̂, or the belief mean μ)."""

    def covariance(self, b, d: int):
        """Σ (d × d) where the estimator has one, else None."""
        return None

    @abstractmethod
    def update(self, b: ca.SX, x: ca.SX, u1: ca.SX, predict: Prediction, d: int) -> ca.SX:
        """b⁺ = g(b, x, u¹) as an expression of the belief b (a purely symbolic vector), the
        state x before the step and the observed u¹; ``predict(θ)`` = π¹(x; θ)."""

    def validate(self, d: int, m1: int, where: str) -> None:
        """Check the estimator's numbers against θ's dimension d and player 1's control size."""

    def with_initial(self, initial) -> "Estimator":
        """A copy with another prior (mean) θ̂₀."""
        raise NotImplementedError

    #: the estimator's numbers a learner model is made of: public name -> attribute
    PARAMETERS: dict[str, str] = {}

    def parameter_values(self, m1: int) -> dict[str, np.ndarray]:
        """The current value of every parameter in :attr:`PARAMETERS` (scalars as shape ())."""
        return {name: np.asarray(getattr(self, attr), float) for name, attr in self.PARAMETERS.items()}

    def with_parameters(self, **values) -> "Estimator":
        """A copy with some parameters replaced; values may be CasADi expressions (the learner
        fit builds g with symbolic α, θ̂₀, μ₀, Σ₀, R). Numbers are not validated here."""
        unknown = set(values) - set(self.PARAMETERS)
        if unknown:
            raise ScenarioError(f"{self.kind} estimator has no parameter '{sorted(unknown)[0]}' "
                                f"(parameters: {', '.join(self.PARAMETERS)})")
        out = copy.copy(self)
        for name, value in values.items():
            setattr(out, self.PARAMETERS[name], value)
        return out


def _symbolic(value) -> bool:
    return isinstance(value, (ca.SX, ca.MX))


def finite_vector(value, size: int, what: str) -> np.ndarray:
    """``value`` as a flat float vector of ``size`` finite entries, or a ScenarioError naming it."""
    arr = np.atleast_1d(np.asarray(value, dtype=float)).ravel()
    if arr.size != size:
        raise ScenarioError(f"{what} has {arr.size} entries, expected {size}")
    if not np.all(np.isfinite(arr)):
        raise ScenarioError(f"{what} contains non-finite numbers: {arr}")
    return arr


class GradientMLE(Estimator):
    """θ̂⁺ = θ̂ − α ∇_θ̂ ‖u¹ − π¹(x; θ̂)‖² (exact gradient; the paper's α is 2α here)."""

    kind = "gradient_mle"
    PARAMETERS = {"step": "step", "initial": "initial"}

    def __init__(self, step: float, initial):
        self.step = float(step)
        self.initial = np.atleast_1d(np.asarray(initial, dtype=float)).ravel()

    def size(self, d):
        return d

    def initial_state(self, d):
        return self.initial if _symbolic(self.initial) else np.array(self.initial, float).ravel()

    def mean(self, b, d):
        return b

    def update(self, b, x, u1, predict, d):
        residual = u1 - predict(b)
        return b - self.step * ca.gradient(ca.sumsqr(residual), b)

    def validate(self, d, m1, where):
        if not (np.isfinite(self.step) and self.step > 0):
            raise ScenarioError(f"{where}: gradient-MLE step α must be positive, got {self.step}")
        self.initial = finite_vector(self.initial, d, f"{where}: initial estimate θ̂₀ (dim θ)")

    def with_initial(self, initial):
        return GradientMLE(self.step, initial)


class GaussianBelief(Estimator):
    """Gaussian belief N(μ, Σ) with the Bayes (Kalman) update of paper Sec. V-B."""

    kind = "gaussian"
    PARAMETERS = {"prior_mean": "mean0", "prior_cov": "cov0", "noise_cov": "noise_cov"}

    def __init__(self, mean, cov, noise_cov=None):
        self.mean0 = np.atleast_1d(np.asarray(mean, dtype=float)).ravel()
        self.cov0 = np.atleast_2d(np.asarray(cov, dtype=float))
        self.noise_cov = None if noise_cov is None else np.atleast_2d(np.asarray(noise_cov, float))

    def size(self, d):
        return d + d * d

    def initial_state(self, d):
        if _symbolic(self.mean0) or _symbolic(self.cov0):
            return ca.vertcat(ca.vec(ca.SX(self.mean0)), ca.vec(ca.SX(self.cov0)))
        return np.concatenate([np.ravel(self.mean0), np.asarray(self.cov0).ravel(order="F")])

    def parameter_values(self, m1):
        return {"prior_mean": np.asarray(self.mean0, float), "prior_cov": np.asarray(self.cov0, float),
                "noise_cov": np.eye(m1) if self.noise_cov is None else np.asarray(self.noise_cov, float)}

    def mean(self, b, d):
        return b[:d]

    def covariance(self, b, d):
        return ca.reshape(b[d:], d, d)

    def update(self, b, x, u1, predict, d):
        mu, cov = self.mean(b, d), self.covariance(b, d)
        theta = ca.SX.sym("theta_lin", d)
        gain_expr = ca.jacobian(predict(theta), theta)          # G = ∂π¹/∂θ
        G = ca.substitute(gain_expr, theta, mu)
        m1 = u1.numel()
        R = ca.DM.eye(m1) if self.noise_cov is None else ca.SX(self.noise_cov)
        S = R + G @ cov @ G.T
        K = ca.solve(S, G @ cov).T                              # Σ Gᵀ S⁻¹ (S, Σ symmetric)
        mu_next = mu + K @ (u1 - predict(mu))
        cov_next = cov - K @ G @ cov
        cov_next = 0.5 * (cov_next + cov_next.T)
        return ca.vertcat(mu_next, ca.vec(cov_next))

    def validate(self, d, m1, where):
        self.mean0 = finite_vector(self.mean0, d, f"{where}: prior mean μ₀ (dim θ)")
        if self.cov0.shape == (1, 1) and d > 1:
            self.cov0 = self.cov0[0, 0] * np.eye(d)
        if self.cov0.shape != (d, d) or not np.all(np.isfinite(self.cov0)):
            raise ScenarioError(f"{where}: prior covariance Σ₀ must be a finite {d}×{d} matrix, "
                                f"got {self.cov0.tolist()}")
        if not np.allclose(self.cov0, self.cov0.T):
            raise ScenarioError(f"{where}: prior covariance Σ₀ must be a symmetric positive definite "
                                f"{d}×{d} matrix; it is not symmetric: {self.cov0.tolist()}")
        if np.linalg.eigvalsh(self.cov0).min() <= 0:
            raise ScenarioError(f"{where}: prior covariance Σ₀ must be a symmetric positive definite "
                                f"{d}×{d} matrix; its eigenvalues are {np.linalg.eigvalsh(self.cov0).tolist()}"
                                f": {self.cov0.tolist()}")
        if self.noise_cov is not None:
            if self.noise_cov.shape == (1, 1) and m1 > 1:
                self.noise_cov = self.noise_cov[0, 0] * np.eye(m1)
            if self.noise_cov.shape != (m1, m1) or not np.allclose(self.noise_cov, self.noise_cov.T) \
                    or np.linalg.eigvalsh(self.noise_cov).min() <= 0:
                raise ScenarioError(f"{where}: likelihood covariance must be a symmetric positive "
                                    f"definite {m1}×{m1} matrix (player 1 has {m1} controls), got "
                                    f"{self.noise_cov.tolist()}")

    def with_initial(self, initial):
        return GaussianBelief(initial, self.cov0, self.noise_cov)
