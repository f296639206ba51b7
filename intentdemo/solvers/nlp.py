"""Player 1's demonstration problem (paper eq. (1)) as a multiple-shooting NLP solved by Ipopt.

Over the augmented state z = (x, beliefs, θ*) with the same maps the iLQR uses
(:attr:`ILQProblem.dynamics`, ``stage``, ``terminal``; per-step data p_t = the game policies)::

    min   Σ_{t<H} c̄_t(z_t, u¹_t; p_t) + c̄_T(z_H)
    s.t.  z_0 − z̄_0 = 0,   F_t(z_t, u¹_t; p_t) − z_{t+1} = 0,          t = 0..H−1
          u_lo ≤ u¹_t ≤ u_hi,   h_lo ≤ h(z_t, u¹_t; p_t) ≤ h_hi          (bounds, path constraints)
          h_T,lo ≤ h_T(z_H) ≤ h_T,hi                                    (terminal constraints)

The decision vector is interleaved, w = (z_0, u_0, z_1, u_1, …, z_H), and so is the constraint
vector, g = (z_0 − z̄_0, [F_0 − z_1; h_0], …, [F_{H−1} − z_H; h_{H−1}], h_T), which keeps the KKT
matrix banded for MUMPS. z̄_0 and the policy data p_t are parameters of one Ipopt instance, so
re-solves (another z̄_0, receding horizon) reuse it.

Multipliers: CasADi's Lagrangian is f + λ_gᵀg, so at a KKT point the multiplier of
F_t − z_{t+1} = 0 is the costate ζ_{t+1} = ∇V_{t+1}(z_{t+1}) and that of z_0 − z̄_0 = 0 is −ζ_0.
This is how iLQR's value gradients (``ILQRResult.costates``) warm-start the duals.

Starts: ``cold`` (rollout of zero controls, clipped to the bounds; Ipopt's default
initialisation), ``warm_primal`` (the iLQR trajectory, default initialisation of the duals),
``warm_primal_dual`` (the iLQR trajectory and costates with ``warm_start_init_point = yes`` and
lowered push/frac and μ_init so that Ipopt does not move them away).

:func:`solve_nlp` follows the solver convention of :mod:`.result`. Only Ipopt's
``Solve_Succeeded`` counts as converged; any other status is a result with ``converged = False``
whose ``reason`` names the constraint that is most violated. Invalid input (bad bounds, wrong
shapes, non-finite parameters) and non-finite scenario expressions at the initial guess raise a
:class:`SolverError` before Ipopt is called, naming the expression, step and variable.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import os
import re
import sys
import tempfile
from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from ..io.errors import ConfigError, SolverError
from ..io.log import IterationTable, summary
from .policy import AffinePolicy
from .problem import ILQProblem
from .result import SolverResult
from .lq.riccati import lq_feedback_nash

STARTS = ("cold", "warm_primal", "warm_primal_dual", "passive", "perturbed")
#: the NLP's iteration table (logged after the solve from Ipopt's statistics)
ITERATION_COLUMNS = [("iter", 5, "d"), ("objective", 18, ".10e"), ("inf_pr", 10, ".2e"),
                     ("inf_du", 10, ".2e"), ("mu", 10, ".2e"), ("step", 10, ".2e"),
                     ("reg", 9, ".1e")]
CLOSED_LOOP = ("tvlqr", "receding")

_STATUS_HINTS = {
    "Solved_To_Acceptable_Level": "only Ipopt's looser 'acceptable' tolerance was reached",
    "Infeasible_Problem_Detected": "the constraints are locally infeasible",
    "Maximum_Iterations_Exceeded": "the iteration limit was reached",
    "Restoration_Failed": "the feasibility restoration phase failed",
    "Invalid_Number_Detected": "a scenario expression returned NaN or inf during the iterations",
    "Search_Direction_Becomes_Too_Small": "the search direction became too small",
    "Diverging_Iterates": "the iterates diverged",
    "Error_In_Step_Computation": "the Newton step could not be computed",
    "Not_Enough_Degrees_Of_Freedom": "there are more equality constraints than variables",
    "Maximum_CpuTime_Exceeded": "the time limit was reached",
    "Maximum_WallTime_Exceeded": "the time limit was reached",
}


@dataclass
class NLPOptions:
    """Ipopt settings (every field is a YAML key under ``solver.nlp``)."""

    tolerance: float = 1e-9            #: Ipopt ``tol`` (scaled KKT error at convergence)
    constraint_tolerance: float = 1e-9  #: Ipopt ``constr_viol_tol`` (absolute)
    max_iterations: int = 1000         #: Ipopt ``max_iter``
    warm_mu_init: float = 1e-4         #: μ_init of the primal+dual warm start
    warm_bound_push: float = 1e-9      #: warm_start_(slack_)bound_push/frac of the primal+dual start
    warm_mult_bound_push: float = 1e-9  #: warm_start_mult_bound_push of the primal+dual warm start
    print_level: int = 0               #: Ipopt ``print_level`` (0 silent, 5 one line per iteration)


def ipopt_options(o: NLPOptions, warm: bool) -> dict:
    """The Ipopt options of the default-initialised or the primal+dual warm-started instance."""
    ipopt = {"tol": o.tolerance, "constr_viol_tol": o.constraint_tolerance,
             "max_iter": o.max_iterations, "print_level": o.print_level, "sb": "yes",
             "linear_solver": "mumps"}
    if warm:
        ipopt.update({"warm_start_init_point": "yes", "mu_init": o.warm_mu_init,
                      "warm_start_bound_push": o.warm_bound_push,
                      "warm_start_bound_frac": o.warm_bound_push,
                      "warm_start_slack_bound_push": o.warm_bound_push,
                      "warm_start_slack_bound_frac": o.warm_bound_push,
                      "warm_start_mult_bound_push": o.warm_mult_bound_push})
    return ipopt


_ACCEPTED: set[str] = set()   # Ipopt option sets already accepted in this process


def check_options(o: NLPOptions, where: str) -> None:
    """Let Ipopt check the options of both instances before any solve (an Ipopt built for
    min x², never solved); a refused value is a ConfigError naming ``solver.nlp.<key>``."""
    x = ca.SX.sym("x")
    for warm in (False, True):
        options = ipopt_options(o, warm)
        if repr(options) in _ACCEPTED:
            continue
        with tempfile.TemporaryFile("w+") as log:
            try:
                with _stdout_to(log):
                    ca.nlpsol("check_options", "ipopt", {"x": x, "f": x ** 2},
                              {"print_time": False, "ipopt": options})
                _ACCEPTED.add(repr(options))
                continue
            except RuntimeError as exc:
                log.seek(0)
                report = log.read() + str(exc)
        name = re.search(r"Option: (\w+)|No such IPOPT option: (\w+)", report)
        name = name and (name.group(1) or name.group(2))
        allowed = re.search(r"^\s*(\S+ <=? \(.*\) <=? \S+)\s*$", report, re.M)
        marker = object()
        keys = [f.name for f in dataclasses.fields(o)
                if ipopt_options(dataclasses.replace(o, **{f.name: marker}), warm).get(name) is marker]
        key = f"solver.nlp.{keys[0]}" if keys else "solver.nlp"
        raise ConfigError(f"{where}: key '{key}': Ipopt refuses {name} = {options.get(name)!r}"
                          + (f" (allowed: {allowed.group(1)})" if allowed else ""))


@contextlib.contextmanager
def _stdout_to(file):
    """Redirect file descriptor 1 (where Ipopt prints) to ``file`` for the block."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        os.dup2(file.fileno(), 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


@dataclass(frozen=True)
class Layout:
    """Where every variable and constraint sits: every offset of the NLP is computed here.

    w = (z_0, u_0, z_1, u_1, …, z_{H−1}, u_{H−1}, z_H) and
    g = (z_0 − z̄_0, [F_0 − z_1; h_0], …, [F_{H−1} − z_H; h_{H−1}], h_T).
    """

    H: int    #: horizon
    nz: int   #: state size
    m: int    #: control size
    nh: int   #: path constraints per step
    nT: int = 0  #: terminal constraints (on z_H)

    @property
    def n_w(self) -> int:
        return (self.nz + self.m) * self.H + self.nz

    @property
    def n_g(self) -> int:
        return self.nz + (self.nz + self.nh) * self.H + self.nT

    def pack(self, Z: np.ndarray, U: np.ndarray) -> np.ndarray:
        """w from Z (H+1, nz) and U (H, m)."""
        return np.concatenate([np.hstack([Z[:self.H], U]).ravel(), Z[self.H]])

    def unpack(self, w) -> tuple[np.ndarray, np.ndarray]:
        """(Z (H+1, nz), U (H, m)) from w."""
        w = np.asarray(w, float).ravel()
        k = (self.nz + self.m) * self.H
        ZU = w[:k].reshape(self.H, self.nz + self.m)
        return np.vstack([ZU[:, :self.nz], w[k:]]), ZU[:, self.nz:].copy()

    def unpack_symbolic(self, w: ca.MX) -> tuple[ca.MX, ca.MX]:
        """(Z (nz × H+1), U (m × H)) from a symbolic w (CasADi's column-major layout)."""
        k = (self.nz + self.m) * self.H
        ZU = ca.reshape(w[:k], self.nz + self.m, self.H)
        return ca.horzcat(ZU[:self.nz, :], w[k:]), ZU[self.nz:, :]

    def join_rows(self, initial, dynamics, path, terminal=()) -> np.ndarray:
        """g-shaped vector (values, bounds or multipliers) from its initial-condition rows (nz,),
        dynamics rows (H, nz), path-constraint rows (H, nh) and terminal rows (nT,)."""
        return np.concatenate([initial, np.hstack([dynamics, path]).ravel(), terminal])

    def join_rows_symbolic(self, initial: ca.MX, dynamics: ca.MX, path: ca.MX | None,
                           terminal: ca.MX | None = None) -> ca.MX:
        """g from symbolic rows: initial (nz), dynamics (nz × H), path (nh × H) or None,
        terminal (nT) or None."""
        per_step = dynamics if path is None else ca.vertcat(dynamics, path)
        return ca.vertcat(initial, ca.vec(per_step), *([] if terminal is None else [terminal]))

    def split_rows(self, g) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(initial (nz,), dynamics (H, nz), path (H, nh)) of a g-shaped vector (its terminal
        rows: the last nT)."""
        g = np.asarray(g, float).ravel()
        steps = g[self.nz:self.n_g - self.nT].reshape(self.H, self.nz + self.nh)
        return g[:self.nz], steps[:, :self.nz], steps[:, self.nz:]

    def fixed_before(self, k: int) -> int:
        """Entries of w holding z_0..z_k and u_0..u_{k−1} (fixed in a tail problem from step k)."""
        return (self.nz + self.m) * k + self.nz

    def rows_before(self, k: int) -> int:
        """Rows of g of the initial condition and of steps t < k (relaxed in that tail problem)."""
        return self.nz + (self.nz + self.nh) * k

    def row(self, i: int) -> tuple[str, int, int]:
        """Row i of g as (kind 'initial' | 'dynamics' | 'path' | 'terminal', step t, index
        within the kind)."""
        if i < self.nz:
            return "initial", 0, i
        if i >= self.n_g - self.nT:
            return "terminal", self.H, i - (self.n_g - self.nT)
        t, r = divmod(i - self.nz, self.nz + self.nh)
        return ("dynamics", t, r) if r < self.nz else ("path", t, r - self.nz)

    def variable(self, i: int) -> tuple[str, int, int]:
        """Entry i of w as (kind 'z' | 'u', step t, component)."""
        t, r = divmod(i, self.nz + self.m)
        return ("z", t, r) if r < self.nz else ("u", t, r - self.nz)


@dataclass
class PathConstraint:
    """lower ≤ h(z, u¹; p) ≤ upper at every t = 0..H−1."""

    name: str
    h: ca.Function  # (z, u¹, p) -> scalar
    lower: float
    upper: float


@dataclass
class TerminalConstraint:
    """lower ≤ h(z_H) ≤ upper at the end."""

    name: str
    h: ca.Function  # z -> scalar
    lower: float
    upper: float


@dataclass
class InitialGuess:
    """Primal (and optionally dual) starting point of one Ipopt solve."""

    start: str
    Z: np.ndarray                    # (H+1, nz)
    U: np.ndarray                    # (H, m)
    lam_g: np.ndarray | None = None  # full constraint-multiplier vector, or None
    lam_x: np.ndarray | None = None  # bound multipliers, or None


@dataclass(kw_only=True)
class NLPResult(SolverResult):
    """One Ipopt solve: ``X`` = Z (H+1, nz), ``cost`` = the objective, ``converged`` only for
    Ipopt's ``Solve_Succeeded``, ``time_s`` = Ipopt's wall time (stats t_wall_total)."""

    start: str                       #: the initial guess's name
    kkt_error: dict                  #: final primal / dual infeasibility reported by Ipopt
    max_constraint_violation: float  #: recomputed here from the returned point
    lam_g: np.ndarray                #: constraint multipliers
    lam_x: np.ndarray                #: bound multipliers
    costates: np.ndarray             #: ζ_t read off the multipliers, (H+1, nz)


class DemonstrationNLP:
    """The multiple-shooting NLP over the horizon T of an ILQProblem.

    ``control_bounds`` = (lower, upper) on u¹ (arrays of length m, ±inf allowed);
    ``path_constraints`` = h(z, u¹; p) with bounds; ``terminal_constraints`` = h(z_H) with
    bounds; ``z_names`` / ``u_names`` label messages;
    ``options`` are the Ipopt settings :func:`solve_nlp` uses unless it is given others.
    """

    def __init__(self, problem: ILQProblem, *, control_bounds: tuple | None = None,
                 path_constraints=(), terminal_constraints=(), z_names=None, u_names=None,
                 options: NLPOptions | None = None):
        if problem.n_costs != 1:
            raise SolverError(f"{problem.name}: the NLP solves single-player problems (one cost)")
        self.problem, self.options = problem, options or NLPOptions()
        self.H = problem.horizon
        nz, m = problem.n, problem.m
        self.nz, self.m = nz, m
        self.z_names = list(z_names) if z_names is not None else [f"z[{i}]" for i in range(nz)]
        self.u_names = list(u_names) if u_names is not None else [f"u[{i}]" for i in range(m)]
        self.constraints = list(path_constraints)
        self.terminal_constraints = list(terminal_constraints)
        self.nh = len(self.constraints)
        self.layout = Layout(self.H, nz, m, self.nh, len(self.terminal_constraints))
        lo, hi = (-np.inf, np.inf) if control_bounds is None else control_bounds
        self.u_lower, self.u_upper = (np.resize(np.asarray(b, float).ravel(), m) if np.size(b) == 1
                                      else np.asarray(b, float).ravel() for b in (lo, hi))
        self._check_bounds()
        self._solvers: dict[tuple, ca.Function] = {}

    # -- multipliers and parameters ------------------------------------------------------------
    def duals_from_costates(self, zeta: np.ndarray) -> np.ndarray:
        """λ_g with −ζ_0 on z_0 = z̄_0, ζ_{t+1} on the dynamics of step t, 0 on path constraints."""
        return self.layout.join_rows(-zeta[0], zeta[1:self.H + 1], np.zeros((self.H, self.nh)),
                                     np.zeros(self.layout.nT))

    def costates_from_duals(self, lam_g) -> np.ndarray:
        initial, dynamics, _ = self.layout.split_rows(lam_g)
        return np.vstack([-initial, dynamics])

    def parameters(self, z0, params) -> np.ndarray:
        """The Ipopt parameter vector (z̄_0, p_0, …, p_{H−1})."""
        params = np.asarray(params, float).reshape(-1, self.problem.n_p)
        if params.shape[0] != self.H:
            raise SolverError(f"{self.problem.name}: the NLP over {self.H} steps needs {self.H} rows "
                              f"of policy data p_t, got {params.shape[0]}")
        return np.concatenate([np.asarray(z0, float).ravel(), params.ravel()])

    # -- symbolic NLP ----------------------------------------------------------------------------
    @cached_property
    def _symbols(self):
        nz, H, n_p = self.nz, self.H, self.problem.n_p
        w = ca.MX.sym("w", self.layout.n_w)
        par = ca.MX.sym("par", nz + n_p * H)
        Z, U = self.layout.unpack_symbolic(w)
        z0, P = par[:nz], ca.reshape(par[nz:], n_p, H)
        pr = self.problem
        gaps = pr.dynamics.map(H)(Z[:, :H], U, P) - Z[:, 1:]
        path = self._h_all.map(H)(Z[:, :H], U, P) if self.nh else None
        end = self._hT_all(Z[:, H]) if self.layout.nT else None
        g = self.layout.join_rows_symbolic(Z[:, 0] - z0, gaps, path, end)
        f = ca.sum2(pr.stage.map(H)(Z[:, :H], U, P)) + pr.terminal(Z[:, H])
        return dict(x=w, p=par, f=f, g=g)

    @cached_property
    def _h_all(self) -> ca.Function:
        pr = self.problem
        z, u, p = ca.SX.sym("z", self.nz), ca.SX.sym("u", self.m), ca.SX.sym("p", pr.n_p)
        return ca.Function("h", [z, u, p], [ca.vertcat(*[c.h(z, u, p) for c in self.constraints])])

    @cached_property
    def _hT_all(self) -> ca.Function:
        z = ca.SX.sym("z", self.nz)
        return ca.Function("h_T", [z], [ca.vertcat(*[c.h(z) for c in self.terminal_constraints])])

    @cached_property
    def _eval(self) -> ca.Function:
        """(w, par) -> (f, g): the NLP's own functions, for the checks done outside Ipopt."""
        s = self._symbols
        return ca.Function("nlp_eval", [s["x"], s["p"]], [s["f"], s["g"]]).expand()

    def _bounds(self, from_step: int = 0, w0=None):
        """lbx, ubx, lbg, ubg; with ``from_step`` k > 0 the knots t < k and z_k are fixed at w0
        and the initial-condition, dynamics and path rows of t < k are relaxed to (−∞, ∞)."""
        lay, nz, H = self.layout, self.nz, self.H
        free = np.full((H + 1, nz), np.inf)
        lbx = lay.pack(-free, np.tile(self.u_lower, (H, 1)))
        ubx = lay.pack(free, np.tile(self.u_upper, (H, 1)))
        h_lo = np.tile([c.lower for c in self.constraints], (H, 1)).reshape(H, self.nh)
        h_hi = np.tile([c.upper for c in self.constraints], (H, 1)).reshape(H, self.nh)
        lbg = lay.join_rows(np.zeros(nz), np.zeros((H, nz)), h_lo,
                            [c.lower for c in self.terminal_constraints])
        ubg = lay.join_rows(np.zeros(nz), np.zeros((H, nz)), h_hi,
                            [c.upper for c in self.terminal_constraints])
        if from_step > 0:
            fixed = lay.fixed_before(from_step)
            lbx[:fixed] = ubx[:fixed] = w0[:fixed]
            relaxed = lay.rows_before(from_step)
            lbg[:relaxed], ubg[:relaxed] = -np.inf, np.inf
        return lbx, ubx, lbg, ubg

    def solver(self, warm: bool, options: NLPOptions | None = None) -> ca.Function:
        """The Ipopt instance with default initialisation, or with the primal+dual warm-start
        options (built on first use per set of ``options``, default the NLP's: expanded to SX,
        exact Hessian of the Lagrangian)."""
        o = options or self.options
        key = (warm, dataclasses.astuple(o))
        if key not in self._solvers:
            self._solvers[key] = ca.nlpsol(f"{self.problem.name}_nlp", "ipopt", self._symbols,
                                           {"expand": True, "print_time": False, "record_time": True,
                                            "ipopt": ipopt_options(o, warm)})
        return self._solvers[key]

    # -- starts ----------------------------------------------------------------------------------
    def cold_start(self, z0, params) -> InitialGuess:
        """Rollout of u¹_t = 0 (clipped to the control bounds)."""
        return self.rollout_start(z0, params, np.zeros((self.H, self.m)), "cold")

    def rollout_start(self, z0, params, U, start: str) -> InitialGuess:
        """The primal start (Z, U) of the controls ``U`` (clipped to the bounds) rolled out from z₀."""
        H, nz, m = self.H, self.nz, self.m
        U = np.clip(np.asarray(U, float).reshape(H, m), self.u_lower, self.u_upper)
        P = np.asarray(params, float).reshape(H, -1)
        Z, _ = self.problem.rollout(np.asarray(z0, float).ravel(), U, np.zeros((H + 1, nz)),
                                    np.zeros((H, m, nz)), np.zeros((H, m)), P)
        return InitialGuess(start, Z, U)

    def warm_start(self, Z, U, costates=None, start: str | None = None) -> InitialGuess:
        """Primal (Z, U) and, if ``costates`` ζ_t are given, duals from them (see module doc)."""
        lam = None if costates is None else self.duals_from_costates(np.asarray(costates, float))
        return InitialGuess(start or ("warm_primal" if costates is None else "warm_primal_dual"),
                            np.asarray(Z, float).copy(), np.asarray(U, float).copy(), lam,
                            None if costates is None else np.zeros(self.layout.n_w))

    def start_from(self, start: str, z0, params, ilqr_result=None) -> InitialGuess:
        """The cold or a warm start (the warm ones need an :class:`ILQRResult`); the ``passive``
        and ``perturbed`` starts are :meth:`rollout_start` s of controls the caller provides."""
        if start == "cold":
            return self.cold_start(z0, params)
        if start not in STARTS[:3]:
            raise SolverError(f"unknown NLP start '{start}' (use one of {', '.join(STARTS[:3])}; "
                              "passive/perturbed starts are rollout_start's)")
        if ilqr_result is None:
            raise SolverError(f"the '{start}' start needs an iLQR solution")
        return self.warm_start(ilqr_result.X, ilqr_result.U,
                               ilqr_result.costates if start == "warm_primal_dual" else None)

    # -- checks ----------------------------------------------------------------------------------
    def _check_bounds(self) -> None:
        name = self.problem.name
        if self.u_lower.size != self.m or self.u_upper.size != self.m:
            raise SolverError(f"{name}: control bounds need {self.m} entries (player 1's controls)")
        for k, (lo, hi) in enumerate(zip(self.u_lower, self.u_upper)):
            if np.isnan(lo) or np.isnan(hi) or lo > hi:
                raise SolverError(f"{name}: infeasible bounds on control '{self.u_names[k]}': "
                                  f"lower {lo} > upper {hi}")
        for kind, constraints in (("path", self.constraints),
                                  ("terminal", self.terminal_constraints)):
            for c in constraints:
                if np.isnan(c.lower) or np.isnan(c.upper) or c.lower > c.upper:
                    raise SolverError(f"{name}: {kind} constraint '{c.name}' has infeasible "
                                      f"bounds lower {c.lower} > upper {c.upper}")

    @cached_property
    def _pieces(self):
        """Per-step values and derivatives that Ipopt will evaluate, labelled for messages."""
        pr = self.problem
        z, u, p = ca.SX.sym("z", self.nz), ca.SX.sym("u", self.m), ca.SX.sym("p", pr.n_p)
        zu = ca.vertcat(z, u)
        F, c, h = pr.dynamics(z, u, p), pr.stage(z, u, p), self._h_all(z, u, p)
        step = ca.Function("pieces", [z, u, p], [F, c, h, ca.jacobian(F, zu), ca.jacobian(c, zu),
                                                 ca.jacobian(h, zu)])
        cT, hT = pr.terminal(z), self._hT_all(z)
        term = ca.Function("pieces_T", [z], [cT, ca.jacobian(cT, z), hT, ca.jacobian(hT, z)])
        u_free = [not ca.depends_on(c_.h(z, u, p), u) for c_ in self.constraints]
        return step.map(self.H), term, u_free

    def _labels(self, kind: str, row: int) -> str:
        if kind == "F":
            return f"the dynamics F_t of '{self.z_names[row]}'"
        if kind == "c":
            return "the stage cost c̄_t"
        if kind == "cT":
            return "the terminal cost c̄_T"
        if kind == "hT":
            return f"terminal constraint '{self.terminal_constraints[row].name}'"
        return f"path constraint '{self.constraints[row].name}'"

    def check_point(self, Z, U, params, what: str) -> None:
        """Raise a SolverError naming the first non-finite value or derivative at (Z, U)."""
        step, term, u_free = self._pieces
        P = np.asarray(params, float).reshape(self.H, -1)
        out = [np.asarray(o) for o in step(Z[:self.H].T, U.T, P.T)]
        var_names = self.z_names + [f"u¹ '{n}'" for n in self.u_names]
        nv = self.nz + self.m
        for kind, val, jac in (("F", out[0], out[3]), ("c", out[1], out[4]), ("h", out[2], out[5])):
            rows = val.shape[0]
            for t in range(self.H):
                bad = ~np.isfinite(val[:, t])
                if bad.any():
                    r = int(np.argmax(bad))
                    raise SolverError(f"{self.problem.name}: {self._labels(kind, r)} is "
                                      f"{val[r, t]} at step t = {t} of the {what} "
                                      "(check the scenario expression)")
                J = jac[:, t * nv:(t + 1) * nv].reshape(rows, nv)
                badJ = ~np.isfinite(J)
                if badJ.any():
                    r, v = np.unravel_index(int(np.argmax(badJ)), badJ.shape)
                    raise SolverError(f"{self.problem.name}: the derivative of "
                                      f"{self._labels(kind, r)} with respect to {var_names[v]} is "
                                      f"not finite at step t = {t} of the {what} (check the "
                                      "scenario expression)")
        cT, dcT, hT, dhT = (np.asarray(o) for o in term(Z[self.H]))
        cT, dcT = cT.ravel(), dcT.ravel()
        for r in range(hT.shape[0]):
            if not np.isfinite(hT[r, 0]) or not np.all(np.isfinite(dhT[r])):
                raise SolverError(f"{self.problem.name}: {self._labels('hT', r)} or its derivative "
                                  f"is not finite ({hT[r, 0]}) at t = {self.H} of the {what} "
                                  "(check the scenario expression)")
        if not np.all(np.isfinite(cT)):
            raise SolverError(f"{self.problem.name}: the terminal cost c̄_T is {cT[0]} at "
                              f"t = {self.H} of the {what} (check the scenario expression)")
        if not np.all(np.isfinite(dcT)):
            v = int(np.argmax(~np.isfinite(dcT)))
            raise SolverError(f"{self.problem.name}: the derivative of the terminal cost c̄_T "
                              f"with respect to {self.z_names[v]} is not finite at t = {self.H} "
                              f"of the {what}")
        for k, c_ in enumerate(self.constraints):
            h0 = out[2][k, 0]
            if u_free[k] and not (c_.lower - self.options.constraint_tolerance <= h0
                                  <= c_.upper + self.options.constraint_tolerance):
                raise SolverError(f"{self.problem.name}: path constraint '{c_.name}' does not depend "
                                  f"on player 1's control and is violated by the fixed initial state "
                                  f"z_0 at t = 0 (h = {h0:.6g}, bounds [{c_.lower}, {c_.upper}])")

    def violation(self, Z, U, z0, params) -> tuple[float, str]:
        """Largest violation of any constraint or bound at (Z, U), and which one (with its step)."""
        return self._violation(self.layout.pack(np.asarray(Z, float), np.asarray(U, float)),
                               self.parameters(z0, params))

    def _violation(self, w, par, bounds=None) -> tuple[float, str]:
        lbx, ubx, lbg, ubg = bounds or self._bounds()
        g = np.asarray(self._eval(w, par)[1]).ravel()
        vg = np.maximum(lbg - g, g - ubg)
        vx = np.maximum(lbx - w, w - ubx)
        kg, kx = int(np.argmax(vg)), int(np.argmax(vx))
        if max(vg[kg], vx[kx]) <= 0:
            return 0.0, "none"
        if vg[kg] >= vx[kx]:
            kind, t, r = self.layout.row(kg)
            if kind == "initial":
                return float(vg[kg]), f"the initial condition of '{self.z_names[r]}'"
            if kind == "terminal":
                return float(vg[kg]), f"{self._labels('hT', r)} at t = {t}"
            label = f"the dynamics of '{self.z_names[r]}'" if kind == "dynamics" else \
                f"path constraint '{self.constraints[r].name}'"
            return float(vg[kg]), f"{label} at step t = {t}"
        _, t, r = self.layout.variable(kx)     # only controls have finite bounds
        return float(vx[kx]), f"the bound on control '{self.u_names[r]}' at step t = {t}"

    def resolve_guess(self, result: NLPResult) -> InitialGuess:
        """Primal+dual start at a previous solution (for re-solves)."""
        return InitialGuess("warm_primal_dual", result.X, result.U, result.lam_g, result.lam_x)


def solve_nlp(problem: DemonstrationNLP, x0, *, params=None, init: InitialGuess | None = None,
              options: NLPOptions | None = None, from_step: int = 0) -> NLPResult:
    """Solve the NLP from z̄_0 = ``x0`` with policy data ``params`` (H, n_p) (default zeros) from
    the initial guess ``init`` (default :meth:`DemonstrationNLP.cold_start`) with Ipopt
    ``options`` (default the NLP's); see the module doc for the failure policy.

    ``from_step`` = k > 0 solves the tail problem from z_k = ``x0`` (the guess's knots before
    k are kept fixed; they only add a constant to the objective)."""
    nlp = problem
    name, H, nz, m = nlp.problem.name, nlp.H, nlp.nz, nlp.m
    params = nlp.problem.zero_parameters() if params is None else params
    guess = nlp.cold_start(x0, params) if init is None else init
    Z0, U0 = np.array(guess.Z, float), np.array(guess.U, float)
    if Z0.shape != (H + 1, nz) or U0.shape != (H, m):
        raise SolverError(f"{name}: the {guess.start} initial guess has shapes {Z0.shape}, "
                          f"{U0.shape}; expected {(H + 1, nz)}, {(H, m)}")
    par = nlp.parameters(x0, params)
    if not np.all(np.isfinite(par)):
        raise SolverError(f"{name}: the initial state z̄_0 or the policy data p_t given to the NLP "
                          "contain non-finite numbers")
    if from_step > 0:
        Z0[from_step] = np.asarray(x0, float).ravel()
    nlp.check_point(Z0, U0, params, f"{guess.start} initial guess")
    warm = guess.lam_g is not None
    w0 = nlp.layout.pack(Z0, U0)
    bounds = nlp._bounds(from_step, w0)
    lbx, ubx, lbg, ubg = bounds
    args = dict(x0=w0, p=par, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    if warm:
        args.update(lam_g0=guess.lam_g, lam_x0=np.zeros(nlp.layout.n_w) if guess.lam_x is None
                    else guess.lam_x)
    solver = nlp.solver(warm, options)
    sol = solver(**args)
    st = solver.stats()
    w = np.asarray(sol["x"]).ravel()
    Z, U = nlp.layout.unpack(w)
    viol, where = nlp._violation(w, par, bounds)
    its = st.get("iterations", {})
    kkt = {"primal_infeasibility": float(its["inf_pr"][-1]) if its.get("inf_pr") else np.nan,
           "dual_infeasibility": float(its["inf_du"][-1]) if its.get("inf_du") else np.nan}
    keys = dict(cost="obj", primal_infeasibility="inf_pr", dual_infeasibility="inf_du", mu="mu",
                step="alpha_pr", regularization="regularization_size")
    history = [dict(iteration=k, **{key: float(its[s][k]) for key, s in keys.items() if s in its})
               for k in range(len(its.get("obj", [])))]
    status = st["return_status"]
    f = float(sol["f"])
    converged = bool(status == "Solve_Succeeded" and np.isfinite(f) and np.all(np.isfinite(w)))
    if converged:
        reason = (f"Ipopt: {status} after {st['iter_count']} iterations from the {guess.start} "
                  f"start (largest constraint violation {viol:.3g})")
    else:
        reason = (f"{name}: Ipopt did not converge from the {guess.start} start: {status} "
                  f"({_STATUS_HINTS.get(status, 'see the Ipopt documentation')}) after "
                  f"{st['iter_count']} iterations; the largest constraint violation, {viol:.3g}, "
                  f"is in {where}")
        if status == "Invalid_Number_Detected":
            try:
                nlp.check_point(Z, U, params, "last Ipopt iterate")
            except SolverError as exc:
                reason += f"; {exc}"
    lam_g = np.asarray(sol["lam_g"]).ravel()
    log = logging.getLogger("intentdemo.nlp")
    table = IterationTable(log, f"Ipopt {name} ({guess.start} start)", ITERATION_COLUMNS)
    for h in history:
        table.row(*(h.get(k, np.nan) for k in ("iteration", "cost", "primal_infeasibility",
                                                "dual_infeasibility", "mu", "step",
                                                "regularization")))
    summary(log, f"Ipopt {name}", reason, float(st["t_wall_total"]))
    return NLPResult(X=Z, U=U, cost=f, converged=converged, status=status, reason=reason,
                     iterations=int(st["iter_count"]), time_s=float(st["t_wall_total"]),
                     history=history, start=guess.start, kkt_error=kkt,
                     max_constraint_violation=viol, lam_g=lam_g,
                     lam_x=np.asarray(sol["lam_x"]).ravel(),
                     costates=nlp.costates_from_duals(lam_g))


def feedback_policy(problem: ILQProblem, Z: np.ndarray, U: np.ndarray,
                    params: np.ndarray) -> AffinePolicy:
    """Time-varying LQR about a plan: u¹_t = ū_t − K_t (z − z̄_t), K_t from the LQ approximation
    of the problem along (Z, U) (the gains iLQR would use there). Ignores bounds and path
    constraints."""
    sol = lq_feedback_nash(problem.lq_approximation(Z, U, params), [problem.m], jit=problem.jit, fast_math=problem.fast_math)
    return AffinePolicy(Z[:problem.horizon].copy(), U.copy(), sol.P.copy())


class RecedingHorizon:
    """Teaching law u¹_t(z) by re-solving the NLP from (t, z) to T at every step.

    Step t solves the tail problem over t..T−1 (with p_t..p_{T−1}) in the same Ipopt instance:
    the knots before t are fixed and their constraints relaxed (see :func:`solve_nlp`),
    and the start is the previous solution (primal and dual) with z_t replaced by the measured z.
    """

    def __init__(self, nlp: DemonstrationNLP, params: np.ndarray, plan: NLPResult):
        self.nlp, self.params, self.previous = nlp, np.asarray(params, float), plan
        self.solve_time_s: list[float] = []
        self.iterations: list[int] = []

    def __call__(self, t: int, z: np.ndarray) -> np.ndarray:
        prev = self.previous
        Z = prev.X.copy()
        Z[t] = z
        lam_g = prev.lam_g.copy()
        if t > 0:                                    # multipliers of the relaxed rows
            lam_g[:self.nlp.layout.rows_before(t)] = 0.0
        guess = InitialGuess("receding", Z, prev.U.copy(), lam_g, prev.lam_x.copy())
        try:
            res = solve_nlp(self.nlp, z, params=self.params, init=guess, from_step=t)
        except SolverError as exc:
            raise SolverError(f"receding horizon, step t = {t}: {exc}") from None
        if not res.converged:
            raise SolverError(f"receding horizon, step t = {t}: {res.reason}")
        self.solve_time_s.append(res.time_s)
        self.iterations.append(res.iterations)
        self.previous = res
        return res.U[t]
