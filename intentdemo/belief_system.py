"""The augmented belief system of player 1's demonstration problem (paper eq. (1)).

State z = (x, b², …, bᴺ, θ*): the physical state, every uncertain player's belief vector
(θ̂ʲ for a point estimate, (μʲ, vec Σʲ) for a Gaussian) and the constant true intent θ*, so the
teaching law π̄¹_t(x, θ̂; θ*) is a feedback law in θ* too. With the game policies' data p_t
(see :meth:`AffinePolicy.flat`):

    uʲ = πʲ_t(x; mean(bʲ))           uncertain players act on their estimate,
    uᵏ = πᵏ_t(x; θ*)                  other certain players (if any) on θ*,
    x⁺ = f(x, u¹, u²…uᴺ),  bʲ⁺ = gʲ(bʲ, x, u¹) with π¹_t(x; ·) as the likelihood model,
    c̄_t = ρ1·c¹(x, u; θ*) + ρ2·Σⱼ ‖mean(bʲ) − θ*‖²,   c̄_T = ρ1·c¹_T(x; θ*) + ρ2·Σⱼ ‖mean(bʲ_T) − θ*‖².

For an LQ game with the gradient-MLE estimator this system is linear and c̄ quadratic, so the
demonstration problem is an exact LQR.
"""

from __future__ import annotations

from functools import cached_property

import casadi as ca
import numpy as np

from .scenario import Scenario
from .solvers.compiled import jit_default
from .solvers.problem import ILQProblem


class BeliefSystem:
    """Builds z, F_t(z, u¹; p_t), c̄_t and the closed-loop maps for one scenario and (ρ1, ρ2)."""

    def __init__(self, scenario: Scenario, rho1: float, rho2: float, jit: bool | None = None):
        self.scenario, self.rho1, self.rho2 = scenario, float(rho1), float(rho2)
        self.jit = jit_default() if jit is None else jit
        sc = scenario
        n, d, M = sc.n, sc.d, sum(sc.control_sizes)
        nt = n + d
        self.n_p = M * nt + M + nt
        self.p = ca.SX.sym("p", self.n_p)
        P = ca.reshape(self.p[:M * nt], M, nt)
        u_ref, x_ref = self.p[M * nt:M * nt + M], self.p[M * nt + M:]
        slices = sc.control_slices()

        def policy(i, x, theta):
            return (u_ref - P @ (ca.vertcat(x, theta) - x_ref))[slices[i]]

        self._policy = policy
        self.x = ca.SX.sym("x", n)
        self.theta_star = ca.SX.sym("theta_star", d)
        self.uncertain = [i for i, p in enumerate(sc.players) if p.uncertain]
        self.beliefs = [ca.SX.sym(f"b_{sc.players[j].name}", sc.players[j].estimator.size(d))
                        for j in self.uncertain]
        self.z = ca.vertcat(self.x, *self.beliefs, self.theta_star)
        self.u1 = ca.SX.sym("u1", sc.control_sizes[0])
        f = sc.dynamics_function()
        c, c_T = sc.cost_functions()

        means = {j: sc.players[j].estimator.mean(b, d) for j, b in zip(self.uncertain, self.beliefs)}
        u_all = [self.u1] + [policy(i, self.x, means.get(i, self.theta_star))
                             for i in range(1, len(sc.players))]
        u_all = ca.vertcat(*u_all)
        demo = sum((ca.sumsqr(mu - self.theta_star) for mu in means.values()), ca.SX(0))
        self.z_next = self._next(self.x, f(self.x, u_all), self.u1)
        self.stage_cost = self.rho1 * c(self.x, u_all, self.theta_star)[0] + self.rho2 * demo
        self.terminal_cost = self.rho1 * c_T(self.x, self.theta_star)[0] + self.rho2 * demo
        self._u_all = u_all

    def _next(self, x, x_next, u1):
        """z⁺ given x⁺ and the observed u¹ (beliefs update from the state x before the step)."""
        d = self.scenario.d
        b_next = [self.scenario.players[j].estimator.update(
            b, u1, lambda th: self._policy(0, x, th), d) for j, b in zip(self.uncertain, self.beliefs)]
        return ca.vertcat(x_next, *b_next, self.theta_star)

    def policy(self, i: int, x, theta):
        """πⁱ_t(x; θ) as an expression of x, θ and the policy data p (:attr:`p`): the policy
        family the uncertain players act with and predict player 1 with."""
        return self._policy(i, x, theta)

    # -- sizes and layout ----------------------------------------------------------------------------
    @property
    def nz(self) -> int:
        return self.z.numel()

    def belief_slices(self) -> list[slice]:
        out, start = [], self.scenario.n
        for b in self.beliefs:
            out.append(slice(start, start + b.numel()))
            start += b.numel()
        return out

    def z0(self, x0=None, theta_star=None, beliefs=None) -> np.ndarray:
        """z₀ = (x₀, b₀ of every uncertain player (their priors), θ*)."""
        sc = self.scenario
        x0 = sc.x0 if x0 is None else np.asarray(x0, float).ravel()
        theta = sc.theta_true if theta_star is None else np.asarray(theta_star, float).ravel()
        if beliefs is None:
            beliefs = [sc.players[j].estimator.initial_state(sc.d) for j in self.uncertain]
        return np.concatenate([x0, *beliefs, theta])

    @property
    def z_names(self) -> list[str]:
        """A label for every component of z (used in solver messages)."""
        sc, d = self.scenario, self.scenario.d
        names = list(sc.state_names)
        for j, b in zip(self.uncertain, self.beliefs):
            who = sc.players[j].name
            names += [f"{who}'s belief mean of {sc.theta_names[k]}" if k < d else f"{who}'s belief[{k}]"
                      for k in range(b.numel())]
        return names + [f"θ* {n}" for n in sc.theta_names]

    def nlp_constraints(self) -> dict:
        """Keyword arguments of :class:`DemonstrationNLP`: player 1's control bounds, the
        scenario's path constraints h(x, u; θ*) in z-space (u = (u¹, π²_t(z), …)), and labels."""
        from .solvers.nlp import PathConstraint
        sc = self.scenario
        p1 = sc.players[0]
        bounds = sc.control_bounds.get(p1.name)
        h_xu = [(name, ca.Function(name, [sc.x, sc.u, sc.theta], [expr]), lo, hi)
                for name, expr, lo, hi in sc.path_constraints]
        path = [PathConstraint(name, ca.Function(name, [self.z, self.u1, self.p],
                                                 [h(self.x, self._u_all, self.theta_star)]), lo, hi)
                for name, h, lo, hi in h_xu]
        return dict(control_bounds=None if bounds is None else (bounds.lower, bounds.upper),
                    path_constraints=path, z_names=self.z_names,
                    u_names=[f"{p1.name}_{c}" for c in p1.control_names])

    # -- compiled maps ------------------------------------------------------------------------------
    @cached_property
    def problem(self) -> ILQProblem:
        """Player 1's demonstration problem: z⁺ = F_t(z, u¹; p_t), cost Σ c̄_t + c̄_T."""
        return ILQProblem(self.z, self.u1, self.p, self.z_next, [self.stage_cost],
                          [self.terminal_cost], [self.u1.numel()], self.scenario.horizon,
                          name=f"{self.scenario.name}_demo", jit=self.jit)

    @cached_property
    def observe(self) -> ca.Function:
        """Closed-loop step with executed controls: (z, u_all, p) -> z⁺ (beliefs see u¹)."""
        u = ca.SX.sym("u", sum(self.scenario.control_sizes))
        f = self.scenario.dynamics_function()
        z_next = self._next(self.x, f(self.x, u), u[:self.u1.numel()])
        return ca.Function("observe", [self.z, u, self.p], [z_next])

    @cached_property
    def estimates(self) -> ca.Function:
        """z -> (means (d × N_u), covariances (d × d·N_u) or zeros for point estimates)."""
        sc, d = self.scenario, self.scenario.d
        means, covs = [], []
        for j, b in zip(self.uncertain, self.beliefs):
            est = sc.players[j].estimator
            means.append(est.mean(b, d))
            cov = est.covariance(b, d)
            covs.append(ca.SX.zeros(d, d) if cov is None else cov)
        return ca.Function("estimates", [self.z], [ca.horzcat(*means), ca.horzcat(*covs)])
