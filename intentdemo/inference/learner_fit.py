"""Inferring the learners' estimate dynamics from observed play (the paper's stated open problem).

Given an observed interaction — the states x_t and every player's executed controls u_t,
t = 0..K−1 — and each learner's policy family πⁱ_t(x; θ) (from the config's game solve and
``solver.game.expansion``: the same :meth:`BeliefSystem.policy` the demonstrator plans with),
uncertain player j's controls are

    uʲ_t = πʲ_t(x_t; mean(bʲ_t)) + εʲ_t,   εʲ_t ~ N(0, σⱼ² I),
    bʲ_{t+1} = gʲ(bʲ_t, x_t, u¹_t; q),      bʲ_0 = b₀(q),

with the estimator parameters q: α (``step``) and θ̂₀ (``initial``) for a gradient-MLE point
estimate; μ₀ (``prior_mean``), Σ₀ (``prior_cov``) and the likelihood covariance R (``noise_cov``)
for a Gaussian belief. The free ones (``fit.parameters``) are fitted, the rest stay at the config's
values, by maximum likelihood of the uncertain players' observed controls:

    min_{r, b}  Σⱼ Σ_{t<K} ‖uʲ_t − πʲ_t(x_t; mean(bʲ_t))‖² / (2σⱼ²)
    s.t.        b_0 = b₀(q(r)),   b_{t+1} = g(b_t, x_t, u¹_t; q(r)),  t < K−1,

a multiple-shooting NLP in the belief states solved by Ipopt with the exact Hessian. A covariance
is free through its Cholesky factor L (Σ = LLᵀ whatever the signs). σⱼ is given (``fit.sigma``) or
estimated, σⱼ² = RSSⱼ/(mⱼK) at the optimum (the profile likelihood; with several estimated σⱼ
the weighted fit and the σ update alternate). This is the likelihood of the learners' actions
*conditional* on the observed states and player 1's actions, so it holds whatever player 1 did
(passive, active, or a human).

Uncertainty (Laplace approximation): Cov(r) ≈ H⁻¹, H = ∇²_r NLL(r) of the single-shooting
likelihood (beliefs eliminated) at the optimum, mapped to the reported entries by the delta
method; when σ is estimated the variances are scaled by N/(N − p) (N residuals, p free raw
parameters: the degrees-of-freedom correction of least squares, because σ̂² = RSS/N of the MLE is
biased low by that factor, which matters in short windows such as active_inferred's first
steps; ``diagnostics.dof_factor``). Identifiability is judged on the Hessian scaled to each raw parameter's magnitude
s_k = max(|r_k|, 1) — its entries are nats of log-likelihood per 100 % change of a parameter —: an
eigenvalue below ``rank_tolerance`` × the largest (or below 1e-8 nats) is a direction the data do
not determine; every parameter that moves along it is listed in ``diagnostics.unidentifiable``
and gets ``std = None``, never a confident number. The NLP has no bounds (a bound on a
direction the data leave flat would be pushed away by Ipopt's barrier): ``degenerate`` lists an
α ≤ 0 (not a learner) and covariances with a zero Cholesky diagonal (singular), where the model
or the Laplace approximation breaks down; ``std_exceeds_value`` lists α and covariance entries
whose std exceeds their value.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..games.belief_system import BeliefSystem
from ..io.errors import ConfigError, SolverError
from .observations import Observations

#: free parameters when ``fit.parameters`` is empty, per estimator kind (Σ₀ and R together are not
#: identifiable: scaling both by c leaves every belief mean unchanged)
DEFAULT_FREE = {"gradient_mle": ("step", "initial"), "gaussian": ("prior_mean", "prior_cov")}
COVARIANCES = ("prior_cov", "noise_cov")
POSITIVE = ("step",)
INFORMATION_FLOOR = 1e-8   # nats: a scaled Hessian eigenvalue below this is "no information"


@dataclass
class FitOptions:
    """Learner inference (``intentdemo fit``; every field is a YAML key under ``fit``)."""

    parameters: list[str] = field(default_factory=list)  #: free estimator parameters, 'player.name' or 'name' (every uncertain player); names: step, initial (gradient MLE), prior_mean, prior_cov, noise_cov (Gaussian); default step+initial / prior_mean+prior_cov
    sigma: dict[str, float] = field(default_factory=dict)  #: player -> known action-noise σ of its controls (players not listed: σ estimated)
    steps: int = 0                   #: fit the first K observed steps (0: all of them)
    tolerance: float = 1e-10         #: Ipopt ``tol`` of the fit
    max_iterations: int = 500        #: Ipopt ``max_iter`` of the fit
    rank_tolerance: float = 1e-9     #: scaled-Hessian eigenvalue / largest below which a direction counts as not determined by the data
    models: list[str] = field(default_factory=list)  #: interaction models whose simulated runs are fitted after the experiment, each against the learners' known true parameters (results.json 'fits'; sweep columns fit.<parameter>.*): validation sweeps
    replan_at: int = 0               #: model active_inferred: fit the learner model to the first K steps of its play, then re-plan (0: that model is not run)


# -- the free parameters -------------------------------------------------------------------------
@dataclass(frozen=True)
class FreeField:
    """One free estimator field of uncertain player ``player`` (its index in the scenario)."""

    player: int
    name: str            # player's name
    field: str           # step | initial | prior_mean | prior_cov | noise_cov
    shape: tuple         # natural shape: () | (d,) | (k, k)

    @property
    def n_raw(self) -> int:
        if self.field in COVARIANCES:
            k = self.shape[0]
            return k * (k + 1) // 2
        return int(np.prod(self.shape)) if self.shape else 1

    def natural(self, raw):
        """q(r): the field's value from its raw decision variables (Cholesky for covariances);
        ``raw`` is an SX vector or a numpy array."""
        if self.field in COVARIANCES:
            k = self.shape[0]
            L = ca.SX.zeros(k, k) if isinstance(raw, ca.SX) else np.zeros((k, k))
            idx = 0
            for c in range(k):
                for r in range(c, k):
                    L[r, c] = raw[idx]
                    idx += 1
            return L @ L.T
        return raw[0] if not self.shape else raw

    def raw_start(self, value: np.ndarray) -> np.ndarray:
        if self.field in COVARIANCES:
            L = np.linalg.cholesky(value)
            return np.concatenate([L[c:, c] for c in range(self.shape[0])])
        return np.atleast_1d(value).astype(float).ravel()

    def degenerate_raw(self) -> np.ndarray:
        """Raw entries that must stay away from 0 (α; the Cholesky diagonal of a covariance)."""
        if self.field in POSITIVE:
            return np.ones(1, bool)
        if self.field in COVARIANCES:
            k = self.shape[0]
            return np.concatenate([[True] + [False] * (k - c - 1) for c in range(k)])
        return np.zeros(self.n_raw, bool)

    def entries(self) -> list[tuple[str, tuple]]:
        """Reported names and their index into the natural value."""
        base = f"{self.name}.{self.field}"
        if not self.shape:
            return [(base, ())]
        if len(self.shape) == 1:
            return [(f"{base}[{k}]", (k,)) for k in range(self.shape[0])]
        k = self.shape[0]
        return [(f"{base}[{a},{b}]", (a, b)) for a in range(k) for b in range(a, k)]


def free_fields(system: BeliefSystem, names: list[str], where: str) -> list[FreeField]:
    """The free fields of ``fit.parameters`` ('player.field' or 'field'; empty: the defaults)."""
    sc = system.scenario
    m1 = sc.control_sizes[0]
    uncertain = [sc.players[j] for j in system.uncertain]
    chosen: list[tuple[int, str]] = []
    for spec in names:
        who, _, fld = spec.rpartition(".")
        players = [p for p in uncertain if p.name == who] if who else uncertain
        if who and not players:
            raise ConfigError(f"{where}: key 'fit.parameters': '{spec}': '{who}' is not an uncertain "
                              f"player (uncertain: {', '.join(p.name for p in uncertain)})")
        hits = [p for p in players if fld in p.estimator.PARAMETERS]
        if not hits:
            known = sorted({k for p in players for k in p.estimator.PARAMETERS})
            raise ConfigError(f"{where}: key 'fit.parameters': '{spec}': no such estimator parameter "
                              f"(parameters: {', '.join(known)})")
        chosen += [(sc.players.index(p), fld) for p in hits]
    if not names:
        chosen = [(sc.players.index(p), f) for p in uncertain for f in DEFAULT_FREE[p.estimator.kind]]
    out = []
    for j, fld in dict.fromkeys(chosen):
        value = sc.players[j].estimator.parameter_values(m1)[fld]
        out.append(FreeField(j, sc.players[j].name, fld, value.shape))
    return out


# -- the fit -------------------------------------------------------------------------------------
def sigma_floor(observed: np.ndarray) -> float:
    """The smallest σ̂: 1e-10 × (1 + rms of the observed controls) (noise-free data reach it)."""
    return 1e-10 * (1.0 + float(np.sqrt(np.mean(np.asarray(observed) ** 2))))


@dataclass
class FitResult:
    """The fitted learner model: values and Laplace std of the free parameters, σ, diagnostics."""

    parameters: dict[str, dict]      # name -> {"value", "std"} (std None: not determined)
    sigma: dict[str, float]          # uncertain player -> action-noise σ (fitted or given)
    log_likelihood: float
    converged: bool
    iterations: int
    time_s: float
    diagnostics: dict
    estimators: dict[str, object]    # uncertain player -> its estimator with the fitted values
    beliefs: np.ndarray              # (K+1, nb) fitted belief trajectory b̂_0..b̂_K (all players)
    means: np.ndarray                # (K+1, N_uncertain, d) fitted belief means
    covs: np.ndarray | None          # (K+1, N_uncertain, d, d) for Gaussian beliefs
    predicted: np.ndarray            # (K, Σ mⱼ) πʲ_t(x_t; mean(b̂ʲ_t))
    observed: np.ndarray             # (K, Σ mⱼ) the uncertain players' observed controls
    observations: Observations
    scenario: object = None          # the scenario fitted (set by :func:`fit`)
    fields: list = field(default_factory=list)  # the free FreeFields, in order

    def reproduced_exactly(self) -> dict[str, float]:
        """Player → residual rms of the players whose estimated σ sits at its floor
        (:func:`sigma_floor`): the learner model reproduces their observed controls exactly, as it
        does noise-free play of this very model (e.g. a run of the config being fitted)."""
        floor = sigma_floor(self.observed)
        d = self.diagnostics
        return {n: d["residual_rms"][n] for n, s in self.sigma.items()
                if d["sigma_estimated"][n] and s <= floor}

    def against(self, truth_scenario) -> dict:
        """fit.json's content plus, per parameter, the true value in ``truth_scenario``'s
        estimators, the error and whether the truth is inside value ± 2 std."""
        m1 = truth_scenario.control_sizes[0]
        truth = {}
        for f in self.fields:
            value = truth_scenario.players[f.player].estimator.parameter_values(m1)[f.field]
            for name, idx in f.entries():
                true = float(value[idx]) if idx else float(value)
                est = self.parameters[name]
                err = est["value"] - true
                truth[name] = {"value": true, "error": err, "within_2std":
                               None if est["std"] is None else bool(abs(err) <= 2 * est["std"])}
        return self.to_dict() | {"truth": truth}

    def to_dict(self) -> dict:
        """The content of fit.json."""
        return {"parameters": self.parameters, "sigma": self.sigma,
                "log_likelihood": self.log_likelihood, "converged": self.converged,
                "iterations": self.iterations, "time_s": self.time_s,
                "diagnostics": self.diagnostics}


class LearnerFit:
    """The multiple-shooting maximum-likelihood NLP of one observed interaction (module doc)."""

    def __init__(self, system: BeliefSystem, policy_data: np.ndarray, obs: Observations,
                 options: FitOptions | None = None, where: str = "fit"):
        t0 = time.perf_counter()
        self.system, self.options, self.obs, self.where = system, options or FitOptions(), obs, where
        sc = system.scenario
        o = self.options
        self.K = obs.steps if o.steps == 0 else o.steps
        if o.steps < 0 or self.K > obs.steps:
            raise ConfigError(f"{where}: key 'fit.steps' = {o.steps}, but the observations have "
                              f"{obs.steps} steps")
        if self.K > sc.horizon:
            raise ConfigError(f"{where}: the observations have {self.K} steps, the scenario's "
                              f"horizon is {sc.horizon}")
        if obs.x.shape[1] != sc.n or obs.u.shape[1] != sum(sc.control_sizes):
            raise ConfigError(f"{where}: observations of shape x {obs.x.shape}, u {obs.u.shape} do "
                              f"not fit the scenario ({sc.n} states, {sum(sc.control_sizes)} controls)")
        if not system.uncertain:
            raise ConfigError(f"{where}: scenario '{sc.name}' has no uncertain player to fit")
        names = [p.name for p in sc.players]
        for who, s in o.sigma.items():
            if who not in [names[j] for j in system.uncertain]:
                raise ConfigError(f"{where}: key 'fit.sigma.{who}': not an uncertain player")
            if not (np.isfinite(s) and s > 0):
                raise ConfigError(f"{where}: key 'fit.sigma.{who}' must be a positive number, got {s}")
        self.fields = free_fields(system, o.parameters, where)
        self.n_raw = sum(f.n_raw for f in self.fields)
        self.data = np.asarray(policy_data, float)[:self.K]
        slices = sc.control_slices()
        self.res_slices, start = [], 0
        for j in system.uncertain:
            m = slices[j].stop - slices[j].start
            self.res_slices.append(slice(start, start + m))
            start += m
        self.n_res = start
        self.observed = np.hstack([obs.u[:self.K, slices[j]] for j in system.uncertain])
        self._build()
        self.build_time_s = time.perf_counter() - t0

    # -- symbolic model --------------------------------------------------------------------------
    def _estimators(self, raw):
        """Every uncertain player's estimator with the free fields as expressions of ``raw``."""
        sc, out, k = self.system.scenario, [], 0
        per_player: dict[int, dict] = {}
        for f in self.fields:
            per_player.setdefault(f.player, {})[f.field] = f.natural(raw[k:k + f.n_raw])
            k += f.n_raw
        for j in self.system.uncertain:
            out.append(sc.players[j].estimator.with_parameters(**per_player.get(j, {})))
        return out

    def _build(self) -> None:
        sys_, sc, d = self.system, self.system.scenario, self.system.scenario.d
        raw = ca.SX.sym("r", self.n_raw)
        ests = self._estimators(raw)
        u = ca.SX.sym("u", sum(sc.control_sizes))
        u1 = u[:sc.control_sizes[0]]
        x, p = sys_.x, sys_.p
        slices = sc.control_slices()
        b_next, res = [], []
        for est, j, b in zip(ests, sys_.uncertain, sys_.beliefs):
            b_next.append(est.update(b, x, u1, lambda th, j=j: sys_.policy(0, x, th, learner=j), d))
            res.append(u[slices[j]] - sys_.policy(j, x, est.mean(b, d), learner=j))
        b_all = ca.vertcat(*sys_.beliefs)
        self.nb = b_all.numel()
        self.step = ca.Function("learner_step", [b_all, x, u, p, raw],
                                [ca.vertcat(*b_next), ca.vertcat(*res)])
        self.init = ca.Function("learner_init", [raw],
                                [ca.vertcat(*[ca.vec(ca.SX(e.initial_state(d))) for e in ests])])
        K, nb = self.K, self.nb
        X, U, P = (ca.DM(a.T) for a in (self.obs.x[:K], self.obs.u[:K], self.data))
        weights = ca.MX.sym("w", self.n_res)           # 1/σ² per residual entry (normalised)
        # multiple shooting: w = (r, b_0, …, b_{K−1})
        w = ca.MX.sym("w", self.n_raw + nb * K)
        r, B = w[:self.n_raw], ca.reshape(w[self.n_raw:], nb, K)
        Bn, R = self.step.map(K)(B, X, U, P, ca.repmat(r, 1, K))
        g = ca.vertcat(B[:, 0] - self.init(r), ca.vec(Bn[:, :K - 1] - B[:, 1:]))
        f = ca.sum1(ca.sum2(ca.repmat(weights, 1, K) * R ** 2)) / 2
        ipopt = {"tol": self.options.tolerance, "max_iter": self.options.max_iterations,
                 "print_level": 0, "sb": "yes", "linear_solver": "mumps"}
        self.solver = ca.nlpsol("learner_fit", "ipopt", {"x": w, "p": weights, "f": f, "g": g},
                                {"expand": True, "print_time": False, "ipopt": ipopt})
        self.n_g = g.numel()
        # single shooting (beliefs eliminated) for the Laplace Hessian and the checks
        rs = ca.MX.sym("r", self.n_raw)
        Bs, Rs = self.step.mapaccum("learner_rollout", K)(self.init(rs), X, U, P, ca.repmat(rs, 1, K))
        nll = ca.sum1(ca.sum2(ca.repmat(weights, 1, K) * Rs ** 2)) / 2
        H, grad = ca.hessian(nll, rs)
        self.single = ca.Function("learner_single", [rs, weights], [nll, grad, H, Bs, Rs])

    def raw_start(self) -> np.ndarray:
        m1 = self.system.scenario.control_sizes[0]
        return np.concatenate([f.raw_start(self.system.scenario.players[f.player].estimator
                                           .parameter_values(m1)[f.field]) for f in self.fields]) \
            if self.fields else np.zeros(0)

    def rollout(self, raw: np.ndarray):
        """Beliefs b_1..b_K (nb, K) and residuals (n_res, K) for raw parameters ``raw``."""
        out = self.single(raw, np.ones(self.n_res))
        return np.asarray(out[3]), np.asarray(out[4])

    # -- solve ----------------------------------------------------------------------------------
    def solve(self) -> FitResult:
        t0 = time.perf_counter()
        sc, K = self.system.scenario, self.K
        names = [sc.players[j].name for j in self.system.uncertain]
        given = {n: self.options.sigma[n] for n in names if n in self.options.sigma}
        raw = self.raw_start()
        Bn, _ = self.rollout(raw)
        b0 = np.asarray(self.init(raw)).ravel()
        w0 = np.concatenate([raw, b0, Bn[:, :K - 1].T.ravel()])
        if not np.all(np.isfinite(w0)):
            raise SolverError(f"{self.where}: the learner model of the config gives non-finite "
                              "beliefs on the observed data (the fit has no finite start)")
        sigma = {n: given.get(n, 1.0) for n in names}
        iterations, status = 0, ""
        for rounds in range(1, 31):
            weights = self._weights(sigma)
            args = dict(x0=w0, p=weights, lbg=0.0, ubg=0.0)
            sol = self.solver(**args)
            st = self.solver.stats()
            iterations += int(st["iter_count"])
            status = st["return_status"]
            w0 = np.asarray(sol["x"]).ravel()
            raw = w0[:self.n_raw]
            if len(given) == len(names):
                break
            _, res = self.rollout(raw)
            new = {n: given.get(n, self._sigma_hat(res[sl])) for n, sl in zip(names, self.res_slices)}
            changed = not np.allclose(self._weights(new), weights, rtol=1e-8, atol=0)
            sigma = new
            if not changed:
                break
        nll_w, grad, H, Bs, Rs = (np.asarray(o) for o in self.single(raw, self._weights(sigma, False)))
        converged = status == "Solve_Succeeded" and np.all(np.isfinite(raw))
        N = K * self.n_res
        dof = N / (N - self.n_raw) if len(given) < len(names) and N > self.n_raw else 1.0
        values, stds, diag = self._laplace(raw, H, grad, dof)
        RSS = {n: float(np.sum(Rs[sl] ** 2)) for n, sl in zip(names, self.res_slices)}
        counts = {n: (sl.stop - sl.start) * K for n, sl in zip(names, self.res_slices)}
        loglik = float(sum(-0.5 * counts[n] * np.log(2 * np.pi * sigma[n] ** 2)
                           - RSS[n] / (2 * sigma[n] ** 2) for n in names))
        b0 = np.asarray(self.init(raw)).ravel()
        beliefs = np.vstack([b0, Bs.T])
        means, covs = self._moments(beliefs)
        est_fitted = self._numeric_estimators(raw)
        diag.update({"status": status, "steps": K, "sigma_rounds": rounds,
                     "build_time_s": self.build_time_s,
                     "sigma_estimated": {n: n not in given for n in names},
                     "residual_rms": {n: float(np.sqrt(RSS[n] / counts[n])) for n in names},
                     "max_shooting_gap": float(np.max(np.abs(self._gaps(w0)))) if self.n_g else 0.0})
        return FitResult(
            parameters={k: {"value": values[k], "std": stds[k]} for k in values},
            sigma={n: float(sigma[n]) for n in names}, log_likelihood=loglik,
            converged=bool(converged), iterations=iterations, time_s=time.perf_counter() - t0,
            diagnostics=diag, estimators=est_fitted, beliefs=beliefs, means=means, covs=covs,
            predicted=(self.observed.T - Rs).T, observed=self.observed, observations=self.obs,
            scenario=sc, fields=list(self.fields))

    def _moments(self, beliefs: np.ndarray):
        """Belief means (K+1, N_u, d) and covariances (or None) through the system's estimates map."""
        n, d = self.system.scenario.n, self.system.scenario.d
        Z = np.hstack([np.zeros((len(beliefs), n)), beliefs, np.zeros((len(beliefs), d))])
        return self.system.moments(Z)

    def _gaps(self, w):
        r, B = w[:self.n_raw], w[self.n_raw:].reshape(self.K, self.nb).T
        Bn, _ = self.rollout(r)
        return np.concatenate([B[:, 0] - np.asarray(self.init(r)).ravel(),
                               (Bn[:, :self.K - 1] - B[:, 1:]).ravel()])

    def _weights(self, sigma: dict, normalise: bool = True) -> np.ndarray:
        """1/σⱼ² per residual entry; normalised to a largest weight of 1 for Ipopt."""
        w = np.concatenate([np.full(sl.stop - sl.start, 1.0 / s ** 2)
                            for s, sl in zip(sigma.values(), self.res_slices)])
        return w / w.max() if normalise else w

    def _sigma_hat(self, res: np.ndarray) -> float:
        """σ̂ = sqrt(RSS / count), floored at :func:`sigma_floor` (noise-free data)."""
        return max(float(np.sqrt(np.mean(res ** 2))), sigma_floor(self.observed))

    def _numeric_estimators(self, raw) -> dict:
        sc = self.system.scenario
        out = {}
        for j in self.system.uncertain:
            est = sc.players[j].estimator
            values, k = {}, 0
            for f in self.fields:
                if f.player == j:
                    values[f.field] = np.asarray(f.natural(raw[k:k + f.n_raw]), float).reshape(f.shape) \
                        if f.shape else float(raw[k])
                k += f.n_raw
            out[sc.players[j].name] = est.with_parameters(**values)
        return out

    def _laplace(self, raw, H, grad, dof: float = 1.0):
        """Values, Laplace std (None where not determined) and identifiability diagnostics;
        ``dof`` = N/(N − p) scales the variances when σ was estimated (module doc)."""
        names, values, J_rows, owners = [], {}, [], []
        k = 0
        for fi, f in enumerate(self.fields):
            r_sym = ca.SX.sym("r", f.n_raw)
            nat = f.natural(r_sym)
            fn = ca.Function("nat", [r_sym], [nat, ca.jacobian(ca.vec(nat), r_sym)])
            val, jac = (np.asarray(o) for o in fn(raw[k:k + f.n_raw]))
            for name, idx in f.entries():
                flat = int(np.ravel_multi_index(idx, f.shape, order="F")) if f.shape else 0
                values[name] = float(val.ravel(order="F")[flat])
                row = np.zeros(self.n_raw)
                row[k:k + f.n_raw] = jac[flat]
                J_rows.append(row)
                names.append(name)
                owners.append(fi)
            k += f.n_raw
        J = np.array(J_rows).reshape(len(names), self.n_raw)
        s = np.maximum(np.abs(raw), 1.0)
        Hs = s[:, None] * H * s[None, :]
        lam, V = np.linalg.eigh(0.5 * (Hs + Hs.T)) if self.n_raw else (np.zeros(0), np.zeros((0, 0)))
        top = float(lam.max()) if lam.size else 0.0
        null = lam < max(self.options.rank_tolerance * top, INFORMATION_FLOOR)
        Vn = V[:, null]
        moves = (J * s[None, :]) @ Vn if Vn.size else np.zeros((len(names), 0))
        scale_rep = np.maximum(np.abs([values[n] for n in names]), 1.0)
        unident = [n for i, n in enumerate(names)
                   if moves.shape[1] and np.max(np.abs(moves[i])) / scale_rep[i] > 1e-3]
        Vi, li = V[:, ~null], lam[~null]
        cov_raw = (s[:, None] * (Vi / li) @ Vi.T * s[None, :]) if li.size else np.zeros((self.n_raw,) * 2)
        var = dof * np.einsum("ij,jk,ik->i", J, cov_raw, J)
        stds = {n: (None if n in unident else float(np.sqrt(max(var[i], 0.0))))
                for i, n in enumerate(names)}
        raw_owner = [fi for fi, f in enumerate(self.fields) for _ in range(f.n_raw)]
        check = np.concatenate([f.degenerate_raw() for f in self.fields]) if self.fields else []
        bad = {raw_owner[k] for k in range(self.n_raw) if check[k] and
               (raw[k] <= 1e-6 if self.fields[raw_owner[k]].field in POSITIVE
                else abs(raw[k]) <= 1e-6 * s[k])}
        degenerate = [n for i, n in enumerate(names) if owners[i] in bad]
        weak = [n for n in names if stds[n] is not None and n.split(".")[-1].split("[")[0] in
                (*POSITIVE, *COVARIANCES) and stds[n] > abs(values[n])]
        diag = {"free_parameters": len(names), "raw_parameters": self.n_raw, "dof_factor": dof,
                "hessian_rank": int((~null).sum()),
                "hessian_eigenvalues": lam.tolist(),
                "condition_number": float(top / lam[~null].min()) if (~null).any() else None,
                "unidentifiable": unident, "std_exceeds_value": weak, "degenerate": degenerate,
                "newton_decrement": float(np.sqrt(max(np.ravel(grad) @ cov_raw @ np.ravel(grad), 0.0))),
                "identifiable": not unident}
        return values, stds, diag
