"""An N-cost discrete-time problem x_{t+1} = f(x_t, u_t, p_t) and the compiled maps solvers use.

Both the complete-information game (state x̃ = (x, θ), N players) and player 1's demonstration
problem (state z = (x, θ̂², …, θ̂ᴺ, θ*), one player) are each an :class:`ILQProblem`. ``p_t`` is
a per-step parameter vector (empty for the game; the uncertain players' policy data for the
demonstration).
κ (:attr:`ILQProblem.constants`, default none) are numbers inside f, cᵢ and φᵢ that do not change
the problem's structure (cost weights, ρ1, ρ2): every map takes them as an input, fed from the
problem's :attr:`~ILQProblem.constant_values`, so problems that differ only in them share the maps.

Every map is built once as a CasADi Function (once per process for problems of one structure,
:attr:`ILQProblem.fingerprint`) and evaluated over the whole horizon in one call
(``map`` for the LQ approximation and the costs, ``mapaccum`` for rollouts and for the backward
pass), on the numpy arrays in place (no numpy ↔ DM conversion), so a solver iteration does not
loop over time steps in Python. :meth:`ILQProblem.feedback_nash` fuses the LQ approximation and
the Riccati recursion into one per-step SX Function (structural zeros of the Jacobians and
Hessians are then never multiplied) mapped backwards over the horizon: only (X̄, Ū) go in and
(P, α) come out; :meth:`ILQProblem.open_loop_nash` does the same for the open-loop Nash
equilibrium (:mod:`.lq.open_loop`). ``jit=True`` runs the same Functions as compiled C (cached on
disk, see :mod:`.compiled`; the backward step then in pieces called from a C loop,
:meth:`ILQProblem._backward_function`); the default needs no compiler.
:meth:`ILQProblem.workspace` binds a solve's buffers to the maps once.
:meth:`ILQProblem.fixed_point_tangent` differentiates a converged fixed point with respect to x₀
by one backward and one forward sweep (:mod:`.lq.tangent`).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import threading
import time
from dataclasses import dataclass, field
from functools import cached_property

import casadi as ca
import numpy as np

from ..io.resources import RecentCache
from .compiled import (Evaluator, compile_function, contiguous, evaluator, jit_default,
                       library_plan, tier_seconds)
from .constraints import Augmentation, augment, check_constraints
from .lq.kernels import backward_loop_kernel, open_loop_propagate_kernel, propagate_kernel
from .lq.open_loop import (check_open_loop_gains, open_loop_gains, open_loop_stage_terms,
                           open_loop_step)
from .lq.riccati import (Gains, check_gains, closed_loop, coupled_gains, finalize, reverse_columns,
                         riccati_step, stage_terms, value_products, value_symbols)
from .lq.tangent import (Tangent, TangentSweep, check_tangent, tangent_forward, tangent_step,
                        tangent_terminal)

#: The fixed-point tangent's step is one SX Function when N·n⁴ (the size of its dense products)
#: is at most this, else the batched MX step (:func:`~.lq.tangent.batched_tangent_step`).
#: Platooning (N·n⁴ = 85 683) would have 775 k SX instructions a step. Furniture (512), measured
#: both ways (load 13, CPU time): interpreted 3.9 ms as SX against 1.6 ms as MX, compiled 0.33
#: against 0.79 ms; SX it stays (its results too, to the last digit).
SX_TANGENT_SIZE = 10_000

#: The information structures of the LQ game in the backward pass: feedback Nash (the coupled
#: Riccati recursion, :mod:`.lq.riccati`) or open-loop Nash (:mod:`.lq.open_loop`).
INFORMATION = ("feedback", "open_loop")


def check_information(information: str, where: str) -> None:
    """A ValueError naming ``where`` for an information structure not in :data:`INFORMATION`."""
    if information not in INFORMATION:
        raise ValueError(f"{where}: information structure {information!r} is not one of "
                         f"{', '.join(INFORMATION)}")


#: Horizon maps shared, within a process, by problems of the same fingerprint (the least recently
#: used structures are dropped beyond this many): the points of a sweep that differ only in
#: numbers outside the Functions (x₀, θ*, initial beliefs, seeds) or in the constants κ build them
#: once per worker.
SHARED_STRUCTURES = 8
_shared = RecentCache(SHARED_STRUCTURES)     # fingerprint → (its build lock, its maps)
_build_seconds = [0.0]
_build_depth = threading.local()     # nesting of builds in this thread


def clear_shared_maps() -> None:
    """Forget the shared maps (the next problem of each structure builds its own again)."""
    _shared.clear()


def build_seconds() -> float:
    """Time this process (all its threads) has spent building (and compiling) horizon maps,
    and generating and loading the compiled forms of maps compiled in the background."""
    return _build_seconds[0] + tier_seconds()


def shared_map(build):
    """A cached property whose value is shared by every problem with the same
    :attr:`ILQProblem.fingerprint` in this process (its build time counted in
    :func:`build_seconds`). Threads (a Dask worker's) wanting a map of a structure that is being
    built wait for that build instead of building (and compiling) it again."""
    @functools.wraps(build)
    def get(self):
        lock, maps = _shared.setdefault(self.fingerprint, (threading.RLock(), {}))
        if build.__name__ not in maps:
            with lock:
                if build.__name__ not in maps:
                    t0, depth = time.perf_counter(), getattr(_build_depth, "n", 0)
                    _build_depth.n = depth + 1
                    try:
                        maps[build.__name__] = build(self)
                    finally:
                        _build_depth.n = depth
                    if depth == 0:                # a nested build is in its caller's time
                        with _shared.lock:
                            _build_seconds[0] += time.perf_counter() - t0
        return maps[build.__name__]
    return cached_property(get)


@dataclass
class ILQProblem:
    """Dynamics f(x, u, p; κ), stage costs cᵢ(x, u, p; κ) and terminal costs φᵢ(x; κ), i = 1..N.

    ``control_sizes`` partitions u into the players' controls (one entry for a single-player
    problem). ``horizon`` is T: controls u_0..u_{T−1}, states x_0..x_T. ``jit`` evaluates the
    maps as compiled C code (a C compiler is needed once; results equal the default's; default:
    ``$INTENTDEMO_JIT``). ``fast_math`` (with ``jit``) compiles with fused multiply-adds:
    faster, but the last digits differ from the default's (see :mod:`.compiled`). Set both at
    construction (``dataclasses.replace(problem, jit=True)``).

    ``constants`` κ (SX symbols, default none) with ``constant_values`` (as many numbers): the
    numbers of f, cᵢ, φᵢ that may change without changing the structure. The horizon maps take κ
    as an input (fed from ``constant_values`` by every method here), the fingerprint leaves the
    values out, and :attr:`dynamics`, :attr:`stage`, :attr:`terminal` and :attr:`feedforward`
    are at the values. So a problem with the numbers baked in and one with them as κ give the
    same results, and problems differing only in the values build (and compile) the maps once.

    ``constraints`` (default none): hard constraints g(x, u, p; κ) ≤ 0 (or = 0) on the players
    (:class:`~.constraints.Constraint`), solved by the augmented-Lagrangian solvers of
    :mod:`.augmented_lagrangian` (the unconstrained solvers refuse a problem that has any).
    ``gauss_newton`` (default none): terms (i, terminal, g, w) of player i's stage (terminal)
    cost whose gradient is wᵀ∇g; the LQ approximation leaves their second-order part wᵀ∇²g out
    of the cost Hessian (the Gauss–Newton curvature of the augmented-Lagrangian terms).
    """

    x: ca.SX                 #: the state x (n × 1)
    u: ca.SX                 #: the joint control u (m × 1), the players' blocks in order
    p: ca.SX                 #: the per-step parameters p_t (n_p × 1)
    x_next: ca.SX            #: x⁺ = f(x, u, p; κ)
    stage_costs: list        #: cᵢ(x, u, p; κ), one SX scalar per cost
    terminal_costs: list     #: φᵢ(x; κ), one per cost
    control_sizes: list[int]  #: the players' control dimensions mᵢ (sum m)
    horizon: int             #: T
    name: str = "problem"    #: the name in messages, logs and compiled files
    jit: bool = field(default_factory=jit_default)  #: evaluate the maps as compiled C
    fast_math: bool = False  #: compile with fused multiply-adds (with ``jit``)
    constants: ca.SX = field(default_factory=lambda: ca.SX(0, 1))  #: κ, SX symbols
    constant_values: np.ndarray = field(default_factory=lambda: np.zeros(0))  #: κ's values
    constraints: tuple = ()  #: hard constraints (:class:`~.constraints.Constraint`)
    gauss_newton: tuple = ()  #: terms (i, terminal, g, w) with Gauss–Newton curvature

    def __post_init__(self):
        values = np.asarray(self.constant_values, float).ravel()
        if not (self.constants.is_column() and self.constants.is_valid_input()):
            raise ValueError(f"{self.name}: constants must be a column of distinct SX symbols")
        if values.size != self.constants.numel():
            raise ValueError(f"{self.name}: {self.constants.numel()} constants "
                             f"{self.constants} but {values.size} constant_values")
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise ValueError(f"{self.name}: constant {self.constants[int(bad[0])]} has the "
                             f"non-finite value {values[bad[0]]}")
        self.constant_values = contiguous(values)
        self.constraints = check_constraints(self) if self.constraints else ()

    @property
    def n(self) -> int:
        """The state dimension."""
        return self.x.numel()

    @property
    def m(self) -> int:
        """The joint control dimension."""
        return self.u.numel()

    @property
    def n_p(self) -> int:
        """The parameter dimension."""
        return self.p.numel()

    @property
    def n_costs(self) -> int:
        """N, the number of costs (players)."""
        return len(self.stage_costs)

    @cached_property
    def fingerprint(self) -> str:
        """A hash of everything the horizon maps depend on: the serialised dynamics and costs
        (every number in them, κ as symbols: not their values), the sizes, the name, the
        compile flags and the constraints, if any."""
        inputs = [self.x, self.u, self.p, self.constants]
        f = ca.Function("structure", inputs, [self.x_next, *self.stage_costs, *self.terminal_costs])
        parts = [f.serialize(), self.name, str(self.horizon), str(self.control_sizes),
                 str(self.jit), str(self.fast_math)]
        if self.constraints:
            g = ca.Function("constraints", inputs, [c.g for c in self.constraints])
            parts += [g.serialize(), *(c.signature() for c in self.constraints)]
        if self.gauss_newton:
            terms = ca.Function("gauss_newton", inputs, [e for *_, g, w in self.gauss_newton
                                                         for e in (g, w)])
            parts += [terms.serialize(), str([(i, end) for i, end, *_ in self.gauss_newton])]
        text = "\0".join(parts)
        return hashlib.sha256(text.encode()).hexdigest()

    @cached_property
    def augmentation(self) -> Augmentation:
        """The unconstrained twin the augmented-Lagrangian solvers solve, with the multipliers'
        layout (:func:`.constraints.augment`; built once per problem)."""
        return augment(self)

    # -- one step as CasADi Functions (SX) ---------------------------------------------------------
    @cached_property
    def _steps(self) -> tuple[ca.Function, ca.Function, ca.Function]:
        """f(x, u, p, κ), c(x, u, p, κ), φ(x, κ): what the horizon maps are built from."""
        k = self.constants
        return (ca.Function(f"{self.name}_f", [self.x, self.u, self.p, k], [self.x_next]),
                ca.Function(f"{self.name}_c", [self.x, self.u, self.p, k],
                            [ca.vertcat(*self.stage_costs)]),
                ca.Function(f"{self.name}_cT", [self.x, k], [ca.vertcat(*self.terminal_costs)]))

    @cached_property
    def dynamics(self) -> ca.Function:
        """f(x, u, p) at this problem's constant values."""
        return fix_inputs(self._steps[0], {3: self.constant_values})

    @cached_property
    def stage(self) -> ca.Function:
        """c(x, u, p) → (c₁, …, c_N) at this problem's constant values."""
        return fix_inputs(self._steps[1], {3: self.constant_values})

    @cached_property
    def terminal(self) -> ca.Function:
        """φ(x) → (φ₁, …, φ_N) at this problem's constant values."""
        return fix_inputs(self._steps[2], {1: self.constant_values})

    def _lq_expressions(self):
        """A = ∂f/∂x, B = ∂f/∂u and per cost Q, l, R, r, S (Hessian/gradient blocks in (x, u)),
        as structurally sparse SX expressions of (x, u, p, κ)."""
        x, u, n = self.x, self.u, self.n
        xu = ca.vertcat(x, u)
        Q, l, R, r, S = [], [], [], [], []
        for i, c in enumerate(self.stage_costs):
            H, g = ca.hessian(c, xu)
            if self.gauss_newton:
                H = H - self._second_order_part(i, False, xu)
            Q.append(H[:n, :n]), l.append(g[:n]), R.append(H[n:, n:]), r.append(g[n:])
            S.append(H[n:, :n])
        return ca.jacobian(self.x_next, x), ca.jacobian(self.x_next, u), Q, l, R, r, S

    def _terminal_expressions(self):
        """Per terminal cost φᵢ: its Hessian and gradient in x."""
        out = [ca.hessian(c, self.x) for c in self.terminal_costs]
        if self.gauss_newton:
            out = [(H - self._second_order_part(i, True, self.x), g)
                   for i, (H, g) in enumerate(out)]
        return [H for H, _ in out], [g for _, g in out]

    def _second_order_part(self, i: int, terminal: bool, v: ca.SX) -> ca.SX:
        """Σ wᵀ∇²g (in v) over the Gauss–Newton terms (i, terminal, g, w) of this cost."""
        out = ca.SX(v.numel(), v.numel())
        for j, end, g, w in self.gauss_newton:
            if j == i and end == terminal:
                W = ca.SX.sym("w", g.numel())
                out += ca.substitute(ca.hessian(ca.dot(W, g), v)[0], W, w)
        return out

    # -- horizon maps (MX over the SX steps), evaluated in place -----------------------------------
    def _symbols(self):
        T, n, m = self.horizon, self.n, self.m
        return (ca.MX.sym("X", n, T + 1), ca.MX.sym("U", m, T), ca.MX.sym("Pm", self.n_p, T),
                ca.MX.sym("kappa", self.constants.numel()))

    @shared_map
    def _lq_eval(self) -> Evaluator:
        """(X, U, Pm, κ) → A, B, Q, l, R, r, S in the numpy layout of :meth:`lq_approximation`."""
        T, k = self.horizon, self.constants
        A, B, Q, l, R, r, S = self._lq_expressions()
        step = ca.Function("lq_step", [self.x, self.u, self.p, k],
                           [ca.densify(A.T), ca.densify(B.T), _flat(Q), _cols(l), _flat(R), _cols(r),
                            _flat(S)])
        QT, lT = self._terminal_expressions()
        term = ca.Function("lq_terminal", [self.x, k], [_flat(QT), _cols(lT)])
        X, U, Pm, K = self._symbols()
        A_, B_, Q_, l_, R_, r_, S_ = step.map(T)(X[:, :T], U, Pm, ca.repmat(K, 1, T))
        QT_, lT_ = (ca.densify(v) for v in term(X[:, T], K))   # (a constant call is sparse)
        f = ca.Function(f"{self.name}_lq", [X, U, Pm, K],
                        [A_, B_, ca.horzcat(Q_, QT_), ca.horzcat(l_, lT_), R_, r_, S_])
        return finalize(f, self.jit, self.fast_math)

    def _backward_data(self):
        """The value's symbols (Z, ζ and their per-player lists), ε, the LQ data (A, B and per
        player Q + ε₀I, l, R + ε₁I on the player's own block, r, S) and the terminal value
        (x_T, κ, ε) → (Z_T = Q_T + ε₀I, ζ_T)."""
        n, N, sizes = self.n, self.n_costs, tuple(self.control_sizes)
        Z, zeta, Zl, zl = value_symbols(n, N)
        eps = ca.SX.sym("eps", 2)
        A, B, Q, l, R, r, S = self._lq_expressions()
        Q = [q + eps[0] * ca.SX.eye(n) for q in Q]
        R = [Ri + eps[1] * own_block(sizes, i) for i, Ri in enumerate(R)]
        QT, lT = self._terminal_expressions()
        term = ca.Function(f"{self.name}_value_terminal", [self.x, self.constants, eps],
                           [ca.horzcat(*[ca.densify(q + eps[0] * ca.SX.eye(n)) for q in QT]),
                            _cols(lT)])
        return (Z, zeta, Zl, zl), eps, (A, B, Q, l, R, r, S), term

    def _backward_pieces(self, information: str = "feedback") -> list:
        """The compiled backward step's pieces, with the same arithmetic as the fused SX step of
        :meth:`_backward_function`: ``lq_step`` (x, u, p, κ, ε) → the LQ data's non-constant
        entries (constant ones, such as A's unit diagonal, stay constants in the pieces that use
        them), ``gains_step`` (Z, ζ, data) → (Pᵀ, α, Fᵀ, β, [ZᵢB], [Cᵢ], [cᵢ]) (coupled gains,
        closed loop, every player's stage terms), ``propagate`` (every player's value through the
        closed loop: a hand-written C kernel that rounds exactly like its SX, :mod:`.lq.kernels`)
        and the terminal value. Open loop (:mod:`.lq.open_loop`): Z, ζ are the costate maps Mᵢ, mᵢ,
        ``open_loop_gains_step`` returns [MᵢB] and the open-loop stage terms in the same places,
        and ``open_loop_propagate`` is :func:`~.lq.kernels.open_loop_propagate_kernel`."""
        N, m, sizes = self.n_costs, self.m, tuple(self.control_sizes)
        (Z, zeta, Zl, zl), eps, lq_data, term = self._backward_data()
        data = [structured_symbol(f"d{k}", M) for k, M in enumerate(_flatten(lq_data))]
        lq = ca.Function(f"{self.name}_lq_step", [self.x, self.u, self.p, self.constants, eps],
                         [values for _, _, values in data])
        A, B, Q, l, R, r, S = _split([M for M, _, _ in data], N)
        if information == "feedback":
            ZB = value_products(Zl, B)
            P, alpha = coupled_gains(ZB, zl, A, B, R, r, S, sizes)
            terms = [stage_terms(P, alpha, Q[i], l[i], R[i], r[i], S[i]) for i in range(N)]
            prefix, propagate = "", propagate_kernel(f"{self.name}_propagate", A, m, N)
        else:
            P, alpha, ZB = open_loop_gains(Zl, zl, A, B, R, r, S, sizes)
            terms = [open_loop_stage_terms(P, alpha, Q[i], l[i], S[i]) for i in range(N)]
            prefix = "open_loop_"
            propagate = open_loop_propagate_kernel(f"{self.name}_open_loop_propagate", A, m, N)
        F, beta = closed_loop(A, B, P, alpha)
        gains = ca.Function(f"{self.name}_{prefix}gains_step",
                            [Z, zeta, *(free for _, free, _ in data)],
                            [ca.densify(v) for v in (P.T, alpha, F.T, beta, ca.horzcat(*ZB),
                                                     ca.horzcat(*(C for C, _ in terms)),
                                                     ca.horzcat(*(c for _, c in terms)))])
        return [lq, gains, propagate, term]

    @shared_map
    def _backward_eval(self) -> Evaluator:
        """The feedback-Nash backward pass (:meth:`_backward_function`)."""
        return self._backward_function("feedback")

    @shared_map
    def _open_loop_backward_eval(self) -> Evaluator:
        """The open-loop Nash backward pass (:meth:`_backward_function`)."""
        return self._backward_function("open_loop")

    def backward_map(self, information: str) -> Evaluator:
        """The LQ game's backward pass for this information structure (:data:`INFORMATION`)."""
        check_information(information, self.name)
        return self._backward_eval if information == "feedback" else self._open_loop_backward_eval

    def _backward_function(self, information: str) -> Evaluator:
        """(X, U, Pm, κ, ε) → (P, α): the backward step mapped backwards over the horizon from
        the terminal value: the LQ approximation and the Riccati step (feedback) or the
        open-loop step (:func:`~.lq.open_loop.open_loop_step`) at each knot.

        Interpreted, the step is one SX Function (fewest virtual-machine nodes) ``mapaccum``-ed
        over the horizon. Compiled, it is the pieces of :meth:`_backward_pieces` called from a
        C loop over the knots (:func:`~.lq.kernels.backward_loop_kernel`): gcc's time grows faster
        than linearly with a function's size, so the pieces and the loop compile in parallel,
        each into its own object file, linked into one library."""
        T, n, m = self.horizon, self.n, self.m
        tag = "backward" if information == "feedback" else "open_loop_backward"

        def pieces():
            parts = self._backward_pieces(information)
            loop = backward_loop_kernel(f"{self.name}_{tag}",
                                        (n, m, T, self.n_p, self.constants.numel()), *parts)
            return library_plan([*parts, loop], self.fast_math)

        def interpreted():
            (Z, zeta, Zl, zl), eps, lq_data, term = self._backward_data()
            one_step = riccati_step if information == "feedback" else open_loop_step
            Zn, zn, P, alpha = one_step(Zl, zl, *lq_data, tuple(self.control_sizes))
            step = ca.Function(f"{tag}_step", [Z, zeta, self.x, self.u, self.p, self.constants,
                                               eps],
                               [ca.horzcat(*Zn), ca.horzcat(*zn), ca.densify(P.T), ca.densify(alpha)])
            X, U, Pm, K = self._symbols()
            e = ca.MX.sym("eps", 2)
            ZT, zT = (ca.densify(v) for v in term(X[:, T], K, e))
            _, _, Ps, alphas = step.mapaccum(tag, T, 2)(
                ZT, zT, reverse_columns(X[:, :T], 1), reverse_columns(U, 1),
                reverse_columns(Pm, 1), ca.repmat(K, 1, T), ca.repmat(e, 1, T))
            return ca.Function(f"{self.name}_{tag}", [X, U, Pm, K, e],
                               [reverse_columns(Ps, m), reverse_columns(alphas, 1)])
        return evaluator(interpreted, self.jit, pieces, self.fast_math)

    @shared_map
    def _rollout_eval(self) -> Evaluator:
        """mapaccum over T of: u = u_ref − P (x − x_ref) − ε α;  x⁺ = f(x, u, p, κ)."""
        return self._rollout_function(clamped=False)

    @shared_map
    def _clamped_rollout_eval(self) -> Evaluator:
        """The same with u clipped to [lower, upper] (two more inputs, m numbers each)."""
        return self._rollout_function(clamped=True)

    def _rollout_function(self, clamped: bool) -> Evaluator:
        T, n, m = self.horizon, self.n, self.m
        x, u_ref, x_ref = ca.SX.sym("x", n), ca.SX.sym("u_ref", m), ca.SX.sym("x_ref", n)
        Pt, alpha, p = ca.SX.sym("P", n, m), ca.SX.sym("alpha", m), ca.SX.sym("p", self.n_p)
        k = ca.SX.sym("kappa", self.constants.numel())
        eps, lo, hi = ca.SX.sym("step"), ca.SX.sym("lower", m), ca.SX.sym("upper", m)
        u = u_ref - Pt.T @ (x - x_ref) - eps * alpha
        if clamped:
            u = ca.fmin(ca.fmax(u, lo), hi)
        bounds = [lo, hi] if clamped else []
        step = ca.Function("rollout_step", [x, u_ref, x_ref, Pt, alpha, p, k, eps] + bounds,
                           [ca.densify(self._steps[0](x, u, p, k)), u])
        x0, X_ref = ca.MX.sym("x0", n), ca.MX.sym("X_ref", n, T)
        _, U, Pm, K = self._symbols()
        P, A, e = ca.MX.sym("P", n, T * m), ca.MX.sym("alpha", m, T), ca.MX.sym("step")
        L, H = ca.MX.sym("lower", m), ca.MX.sym("upper", m)
        args = [x0, U, X_ref, P, A, Pm, K, e] + ([L, H] if clamped else [])
        mapped = [ca.repmat(b, 1, T) for b in (L, H)] if clamped else []
        f = ca.Function(f"{self.name}_{'clamped_' if clamped else ''}rollout", args,
                        step.mapaccum("rollout", T)(x0, U, X_ref, P, A, Pm, ca.repmat(K, 1, T),
                                                    ca.repmat(e, 1, T), *mapped))
        return finalize(f, self.jit, self.fast_math)

    @shared_map
    def _costs_eval(self) -> Evaluator:
        X, U, Pm, K = self._symbols()
        _, stage, terminal = self._steps
        c = ca.sum2(stage.map(self.horizon)(X[:, :-1], U, Pm, ca.repmat(K, 1, self.horizon))) \
            + terminal(X[:, -1], K)
        f = ca.Function(f"{self.name}_costs", [X, U, Pm, K], [ca.densify(c)])
        return finalize(f, self.jit, self.fast_math)

    @shared_map
    def _constraint_eval(self) -> Evaluator:
        """(X, U, Pm, κ) → (G, G_T): the stage constraints' g at t = 0..T−1 (their rows stacked
        in declaration order) and the terminal ones' at x_T."""
        T, k = self.horizon, self.constants
        rows = [ca.vertcat(ca.SX(0, 1), *(c.g for c in self.constraints if when(c)))
                for when in (lambda c: c.stage, lambda c: c.terminal)]
        step = ca.Function("constraint_step", [self.x, self.u, self.p, k], [ca.densify(rows[0])])
        end = ca.Function("constraint_terminal", [self.x, k], [ca.densify(rows[1])])
        X, U, Pm, K = self._symbols()
        f = ca.Function(f"{self.name}_constraints", [X, U, Pm, K],
                        [step.map(T)(X[:, :T], U, Pm, ca.repmat(K, 1, T)),
                         ca.densify(end(X[:, T], K))])
        return finalize(f, self.jit, self.fast_math)

    @shared_map
    def _feedforward(self) -> ca.Function:
        """The feedback feed-forward (:meth:`_feedforward_function`)."""
        return self._feedforward_function("feedback")

    @shared_map
    def _open_loop_feedforward(self) -> ca.Function:
        """The open-loop feed-forward (:meth:`_feedforward_function`)."""
        return self._feedforward_function("open_loop")

    def _feedforward_function(self, information: str) -> ca.Function:
        """(x₀, U, Pm, κ, ε) → (α, X): the backward pass of ``information`` about the rollout X
        of U, built from the default (interpreted) maps, whatever ``jit`` says, so CasADi can
        differentiate it."""
        plain = self if not self.jit else dataclasses.replace(self, jit=False)
        T, n, m = self.horizon, self.n, self.m
        x0, (_, U, Pm, K), e = ca.MX.sym("x0", n), self._symbols(), ca.MX.sym("eps", 2)
        X, _ = plain._rollout_eval.function(x0, U, ca.MX.zeros(n, T), ca.MX.zeros(n, T * m),
                                            ca.MX.zeros(m, T), Pm, K, 1)
        X = ca.horzcat(x0, X)
        _, alpha = plain.backward_map(information).function(X, U, Pm, K, e)
        tag = "" if information == "feedback" else "_open_loop"
        return ca.Function(f"{self.name}{tag}_feedforward", [x0, U, Pm, K, e], [alpha, X])

    @shared_map
    def _feedforward_jvp(self) -> ca.Function:
        """The forward derivative of :attr:`_feedforward` in one direction; compiled C when
        ``jit``."""
        return self._jvp(self._feedforward)

    @shared_map
    def _open_loop_feedforward_jvp(self) -> ca.Function:
        """The same of :attr:`_open_loop_feedforward`."""
        return self._jvp(self._open_loop_feedforward)

    def _jvp(self, feedforward: ca.Function) -> ca.Function:
        jvp = feedforward.forward(1)
        return compile_function(jvp, self.fast_math) if self.jit is True else jvp

    @cached_property
    def feedforward(self) -> ca.Function:
        """(x₀, U, Pm) → (α, X): the feed-forward of the (unregularised) LQ game about the open-loop
        rollout X of U from x₀, at this problem's constant values. Zero exactly at a fixed point
        of iLQGames, so it is the residual the implicit function theorem differentiates."""
        return self.regularized_feedforward()[0]

    @cached_property
    def feedforward_jvp(self) -> ca.Function:
        """The forward derivative of :attr:`feedforward` in one direction,
        (x₀, U, Pm, α, X, δx₀, δU, δPm) → (δα, δX) (κ fixed: δκ = 0)."""
        return self.regularized_feedforward()[1]

    def regularized_feedforward(self, state_regularization: float = 0.0,
                                control_regularization: float = 0.0,
                                information: str = "feedback"):
        """(:attr:`feedforward`, :attr:`feedforward_jvp`) of the LQ game regularised as
        :meth:`feedback_nash` is (the residual of iLQGames run with these ε), for the
        ``information`` structure (:data:`INFORMATION`: with ``"open_loop"`` the feed-forward of
        the open-loop recursion, zero at an open-loop fixed point)."""
        check_information(information, self.name)
        kappa, eps = self.constant_values, np.array([state_regularization, control_regularization])
        ff, jvp = ((self._feedforward, self._feedforward_jvp) if information == "feedback" else
                   (self._open_loop_feedforward, self._open_loop_feedforward_jvp))
        return (fix_inputs(ff, {3: kappa, 4: eps}),
                fix_inputs(jvp, {3: kappa, 4: eps, 10: np.zeros_like(kappa), 11: np.zeros(2)}))

    @shared_map
    def _tangent_eval(self) -> TangentSweep:
        """The feedback fixed point's tangent sweeps (:meth:`_tangent_sweep`)."""
        return self._tangent_sweep("feedback")

    @shared_map
    def _open_loop_tangent_eval(self) -> TangentSweep:
        """The open-loop fixed point's tangent sweeps (:meth:`_tangent_sweep`)."""
        return self._tangent_sweep("open_loop")

    def _tangent_sweep(self, information: str) -> TangentSweep:
        """(X, U, Pm, κ, ε) → (∂X̄/∂x₀, ∂Ū/∂x₀, α): the fixed-point tangent's backward and
        forward sweeps of the ``information`` structure's recursion (:mod:`.lq.tangent`), their
        step and forward Functions each compiled as a library as ``jit`` says."""
        (Z, zeta, _, _), eps, lq_data, term = self._backward_data()
        kind = ca.SX if self.n_costs * self.n ** 4 <= SX_TANGENT_SIZE else ca.MX
        name = self.name if information == "feedback" else f"{self.name}_open_loop"
        step = tangent_step(name, self.x, self.u, self.p, self.constants, eps, (Z, zeta),
                            lq_data, self.control_sizes, kind, information)
        step, forward = (evaluator(lambda f=f: f, self.jit,
                                   lambda f=f: library_plan([f], self.fast_math), self.fast_math)
                         for f in (step, tangent_forward(name, step, self.horizon, self.n,
                                                         self.m)))
        # the terminal value's derivative (the terminal costs' third derivatives) is evaluated
        # once per sweep: interpreted (compiling it took 13 s of compiler CPU for platooning)
        terminal = Evaluator(tangent_terminal(name, self.x, self.constants, eps, term))
        return TangentSweep(step, terminal, forward, self.horizon, self.n, self.m, self.n_p,
                            self.constants.numel(), self.n_costs)

    def fixed_point_tangent(self, X: np.ndarray, U: np.ndarray, Pm: np.ndarray,
                            state_regularization: float = 0.0,
                            control_regularization: float = 0.0,
                            information: str = "feedback") -> Tangent:
        """The derivative of the iLQGames fixed point (X, U) (regularised by ε as
        :meth:`feedback_nash`; of the open-loop iteration with ``information="open_loop"``)
        with respect to x₀, in every direction: one backward and one forward sweep
        (:mod:`.lq.tangent`). Raises a SolverError naming the step where the tangent's step
        system is singular."""
        check_information(information, self.name)
        eps = np.array([state_regularization, control_regularization], float)
        sweep = self._tangent_eval if information == "feedback" else self._open_loop_tangent_eval
        out = sweep(*self._check(X, U, Pm), self.constant_values, eps)
        check_tangent(out, f"{self.name}: ")
        return out

    # -- numeric evaluation over the horizon (numpy in, numpy out) ---------------------------------
    def _check(self, X, U, Pm):
        T, n, m = self.horizon, self.n, self.m
        for what, a, shape in (("X", X, (T + 1, n)), ("U", U, (T, m)), ("Pm", Pm, (T, self.n_p))):
            if np.shape(a) != shape:
                raise ValueError(f"{self.name}: {what} has shape {np.shape(a)}, expected {shape}")
        return contiguous(X), contiguous(U), contiguous(Pm)

    def lq_approximation(self, X: np.ndarray, U: np.ndarray, Pm: np.ndarray) -> dict:
        """Jacobians/Hessians along (X (T+1, n), U (T, m)) with parameters Pm (T, n_p).

        Returns arrays A (T,n,n), B (T,n,m), Q (T+1,N,n,n), l (T+1,N,n), R (T,N,m,m),
        r (T,N,m), S (T,N,m,n); index T of Q and l is the terminal cost.
        """
        T, n, m, N = self.horizon, self.n, self.m, self.n_costs
        out = dict(A=np.empty((T, n, n)), B=np.empty((T, n, m)), Q=np.empty((T + 1, N, n, n)),
                   l=np.empty((T + 1, N, n)), R=np.empty((T, N, m, m)), r=np.empty((T, N, m)),
                   S=np.empty((T, N, m, n)))
        self._lq_eval([*self._check(X, U, Pm), self.constant_values], list(out.values()))
        return out

    def feedback_nash(self, X: np.ndarray, U: np.ndarray, Pm: np.ndarray, state_regularization:
                      float = 0.0, control_regularization: float = 0.0) -> Gains:
        """Gains (P (T, m, n), α (T, m)) of the LQ game about (X, U) in one call: the same as
        ``lq_feedback_nash`` of the ``lq_approximation`` with ε₀I added to every Q (t = 0..T) and
        ε₁I to each player's own block of R."""
        P, alpha = self._gains(self._backward_eval, X, U, Pm, state_regularization,
                               control_regularization)
        check_gains(P, alpha, f"{self.name}: ")
        return Gains(P, alpha)

    def open_loop_nash(self, X: np.ndarray, U: np.ndarray, Pm: np.ndarray,
                       state_regularization: float = 0.0, control_regularization: float = 0.0
                       ) -> Gains:
        """The open-loop counterpart of :meth:`feedback_nash`: the feedback realisation
        (P, α) of the LQ game's OLNE about (X, U), the same as ``lq_open_loop_nash`` of the
        (regularised) ``lq_approximation``."""
        P, alpha = self._gains(self._open_loop_backward_eval, X, U, Pm, state_regularization,
                               control_regularization)
        check_open_loop_gains(P, alpha, f"{self.name}: ")
        return Gains(P, alpha)

    def _gains(self, backward: Evaluator, X, U, Pm, state_regularization: float,
               control_regularization: float) -> tuple[np.ndarray, np.ndarray]:
        T, n, m = self.horizon, self.n, self.m
        P, alpha = np.empty((T, m, n)), np.empty((T, m))
        eps = np.array([state_regularization, control_regularization], float)
        backward([*self._check(X, U, Pm), self.constant_values, eps], [P, alpha])
        return P, alpha

    def rollout(self, x0, U_ref, X_ref, P, alpha, Pm, *, lower=None, upper=None):
        """States (T+1, n) and controls (T, m) under u_t = u_ref_t − P_t (x_t − x_ref_t) − α_t
        (clipped to [lower, upper] when bounds are given)."""
        T, n, m = self.horizon, self.n, self.m
        X, U = np.empty((T + 1, n)), np.empty((T, m))
        X[0] = x0
        args = [X[0], contiguous(U_ref), contiguous(X_ref[:T]), contiguous(P), contiguous(alpha),
                contiguous(Pm), self.constant_values, np.ones(1)]
        if lower is None and upper is None:
            self._rollout_eval(args, [X[1:], U])
        else:
            bounds = [contiguous(np.broadcast_to(np.full(m, -np.inf) if b is None else b, (m,)))
                      for b in (lower, upper)]
            self._clamped_rollout_eval(args + bounds, [X[1:], U])
        return X, U

    def workspace(self, x0, Pm, state_regularization: float = 0.0,
                  control_regularization: float = 0.0, linearization: ILQProblem | None = None,
                  information: str = "feedback") -> Workspace:
        """Two slots of (X, U, P, α) with the rollout and the fused backward pass of the
        ``information`` structure (:data:`INFORMATION`) bound to them once (see
        :class:`Workspace`); ``linearization`` supplies the backward pass's model."""
        T, n, m = self.horizon, self.n, self.m
        lin = linearization or self
        X = [np.empty((T + 1, n)) for _ in range(2)]
        U, P, alpha = ([np.empty(shape) for _ in range(2)] for shape in ((T, m), (T, m, n), (T, m)))
        for k in range(2):
            X[k][0] = x0
        Pm = contiguous(Pm)
        self._check(X[0], U[0], Pm)
        step = np.ones(1)
        eps = np.array([state_regularization, control_regularization], float)
        kappa = self.constant_values
        rollout = [self._rollout_eval.bind([X[k][0], U[k], X[k][:T], P[k], alpha[k], Pm, kappa,
                                            step], [X[1 - k][1:], U[1 - k]]) for k in range(2)]
        backward_map = lin.backward_map(information)
        backward = [backward_map.bind([X[k], U[k], Pm, lin.constant_values, eps], [P[k], alpha[k]])
                    for k in range(2)]
        return Workspace(X, U, P, alpha, step, rollout, backward)

    def costs(self, X: np.ndarray, U: np.ndarray, Pm: np.ndarray) -> np.ndarray:
        """Each cost's total Σ_t cᵢ(x_t, u_t, p_t) + φᵢ(x_T), shape (N,)."""
        out = np.empty(self.n_costs)
        self._costs_eval([*self._check(X, U, Pm), self.constant_values], [out])
        return out

    def constraint_values(self, X: np.ndarray, U: np.ndarray, Pm: np.ndarray
                          ) -> tuple[np.ndarray, np.ndarray]:
        """The constraints' g along (X, U): stage rows (T, Σ sizes of the stage constraints)
        and terminal ones (Σ sizes of the terminal constraints,), in declaration order."""
        n_stage = sum(c.size for c in self.constraints if c.stage)
        G = np.empty((self.horizon, n_stage))
        GT = np.empty(sum(c.size for c in self.constraints if c.terminal))
        self._constraint_eval([*self._check(X, U, Pm), self.constant_values], [G, GT])
        return G, GT

    def with_constant_values(self, values) -> ILQProblem:
        """This problem at other constant values κ: the same structure, so the same maps (its
        fingerprint is carried over, not recomputed)."""
        out = dataclasses.replace(self, constant_values=values)
        out.__dict__["fingerprint"] = self.fingerprint
        return out

    def zero_parameters(self) -> np.ndarray:
        """p_t = 0 for every step, (T, n_p): the default ``params``."""
        return np.zeros((self.horizon, self.n_p))

    def inlined(self) -> ILQProblem:
        """This problem with κ's values written into its expressions and no constants: the same
        results, but a structure of its own per value set (the reference the constants are
        checked and benchmarked against)."""
        def fix(e):
            return ca.substitute(e, self.constants, ca.DM(self.constant_values))
        return dataclasses.replace(self, x_next=fix(self.x_next),
                                   stage_costs=[fix(c) for c in self.stage_costs],
                                   terminal_costs=[fix(c) for c in self.terminal_costs],
                                   constants=ca.SX(0, 1), constant_values=np.zeros(0),
                                   constraints=tuple(dataclasses.replace(c, g=fix(c.g))
                                                     for c in self.constraints),
                                   gauss_newton=tuple((i, end, fix(g), fix(w))
                                                      for i, end, g, w in self.gauss_newton))


@dataclass
class Workspace:
    """Buffers of an iterative solve, bound to the compiled maps once per solve.

    Slot k holds a nominal (X[k], U[k]) and the gains (P[k], α[k]) of its LQ game.
    ``rollout[k]()`` writes the rollout of u = U[k] − P[k](x − X[k]) − ``step``·α[k] into
    slot 1 − k's nominal; ``backward[k]()`` writes slot k's gains (not checked: see
    :meth:`finite_gains`). Both X[k][0] hold x₀.
    """

    X: list
    U: list
    P: list
    alpha: list
    step: np.ndarray
    rollout: list
    backward: list

    def finite_gains(self, k: int) -> bool:
        return bool(np.isfinite(self.P[k]).all() and np.isfinite(self.alpha[k]).all())


def fix_inputs(f: ca.Function, fixed: dict) -> ca.Function:
    """``f`` (SX or MX) with the inputs at the given indices fixed to numbers, the others kept
    in order (numbers fixed in an SX Function are inlined in its expressions)."""
    sym, kind = (f.sx_in(), ca.SX) if f.is_a("SXFunction") else (f.mx_in(), ca.MX)
    free = [i for i in range(f.n_in()) if i not in fixed]
    args = [kind(ca.DM(fixed[i])) if i in fixed else sym[i] for i in range(f.n_in())]
    return ca.Function(f.name(), [sym[i] for i in free], f.call(args),
                       [f.name_in(i) for i in free], f.name_out())


def _flat(Ms) -> ca.SX:
    """Matrices Mᵢ (a × b) → b × (N·a) with blocks Mᵢᵀ: the numpy layout of a stack (N, a, b)."""
    return ca.densify(ca.horzcat(*[M.T for M in Ms])) if Ms else ca.SX(0, 0)


def _cols(vs) -> ca.SX:
    """Vectors vᵢ → columns: the numpy layout of a stack (N, len(v))."""
    return ca.densify(ca.horzcat(*vs)) if vs else ca.SX(0, 0)


def _flatten(lq_data) -> list:
    """(A, B, [Q], [l], [R], [r], [S]) → [A, B, Q₁..Q_N, l₁.., R₁.., r₁.., S₁..] (:func:`_split`)."""
    A, B, *per_player = lq_data
    return [A, B, *(M for Ms in per_player for M in Ms)]


def _split(data: list, N: int):
    """[A, B, Q₁..Q_N, l₁.., R₁.., r₁.., S₁..] → A, B, [Q], [l], [R], [r], [S]."""
    return data[0], data[1], *(data[2 + k * N:2 + (k + 1) * N] for k in range(5))


def structured_symbol(name: str, M: ca.SX):
    """A symbol with M's sparsity whose constant entries stay constants (so SX still skips
    multiplications by them): (the matrix, the vector of its free symbols, their values in M)."""
    out, free, values = ca.SX(M.sparsity()), [], []
    for k in range(M.nnz()):
        e = M.nz[k]
        if e.is_constant():
            out.nz[k] = e
        else:
            free.append(ca.SX.sym(f"{name}_{k}"))
            values.append(e)
            out.nz[k] = free[-1]
    return out, ca.vertcat(ca.SX(0, 1), *free), ca.vertcat(ca.SX(0, 1), *values)


def own_block(sizes, i: int) -> ca.DM:
    """The m × m selector of player i's own control block (identity there, zero elsewhere)."""
    start = sum(sizes[:i])
    d = np.zeros(sum(sizes))
    d[start:start + sizes[i]] = 1.0
    return ca.sparsify(ca.DM(np.diag(d)))
